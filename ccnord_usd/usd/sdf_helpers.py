"""Small helpers over the Sdf layer API (authoring without composing: fast, no asset resolution)."""

from __future__ import annotations

from typing import Any

from pxr import Sdf


def add_attr(prim: Sdf.PrimSpec, name: str, type_name: Sdf.ValueTypeName, value: Any, *, uniform: bool = False,
             interpolation: str | None = None) -> Sdf.AttributeSpec:
    """Author attribute ``name`` with a default ``value`` on ``prim``."""
    variability = Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying
    attr = Sdf.AttributeSpec(prim, name, type_name, variability)
    if value is not None:
        attr.default = value
    if interpolation is not None:
        attr.SetInfo("interpolation", interpolation)
    return attr


def connect(prim: Sdf.PrimSpec, name: str, type_name: Sdf.ValueTypeName, source: str) -> Sdf.AttributeSpec:
    """Author an attribute connected to the property path ``source``."""
    attr = Sdf.AttributeSpec(prim, name, type_name, Sdf.VariabilityVarying)
    attr.connectionPathList.explicitItems.append(Sdf.Path(source))
    return attr


def add_rel(prim: Sdf.PrimSpec, name: str, target: str) -> Sdf.RelationshipSpec:
    """Author relationship ``name`` targeting ``target``."""
    rel = Sdf.RelationshipSpec(prim, name, custom=False)
    rel.targetPathList.explicitItems.append(Sdf.Path(target))
    return rel


def apply_api(prim: Sdf.PrimSpec, *schemas: str) -> None:
    """Prepend applied API schemas to ``prim``'s apiSchemas list op."""
    prim.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=list(schemas)))
