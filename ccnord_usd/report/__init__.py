"""Dataset reports: per-image statistics of the canonical renders and a contact sheet (``ccnord stats``)."""
