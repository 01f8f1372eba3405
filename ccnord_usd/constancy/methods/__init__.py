"""Illuminant estimators: pure functions ``f(image, mask=None, **parameters) -> (3,) unit RGB``.

See :mod:`ccnord_usd.constancy._image` for the shared conventions (NaN/Inf
rejected, the negative-pixel policy (absolute values where a method needs non-negative
quantities, as van de Weijer's ``general_cc.m`` does), masks and fallbacks, unit-norm non-negative output).
"""

from ccnord_usd.constancy.methods.bb_cc import bb_cc
from ccnord_usd.constancy.methods.docc import docc
from ccnord_usd.constancy.methods.general import general_cc
from ccnord_usd.constancy.methods.gray_edge import gray_edge_1, gray_edge_2
from ccnord_usd.constancy.methods.gray_world import gray_world
from ccnord_usd.constancy.methods.grayness_index import grayness_index
from ccnord_usd.constancy.methods.lsrs import lsrs
from ccnord_usd.constancy.methods.msgp import msgp
from ccnord_usd.constancy.methods.pca import pca
from ccnord_usd.constancy.methods.shades_of_gray import shades_of_gray
from ccnord_usd.constancy.methods.weighted_gray_edge import weighted_gray_edge

__all__ = [
    "bb_cc",
    "docc",
    "general_cc",
    "gray_edge_1",
    "gray_edge_2",
    "gray_world",
    "grayness_index",
    "lsrs",
    "msgp",
    "pca",
    "shades_of_gray",
    "weighted_gray_edge",
]
