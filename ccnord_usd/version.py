"""Version of the generator; written into every stage and manifest."""

__version__ = "0.1.0"

#: Version of the manifest format.  A manifest with a newer major version is rejected.
MANIFEST_FORMAT_VERSION = 1
