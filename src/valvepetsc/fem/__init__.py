"""Reference elements and quadrature (pure numpy)."""
