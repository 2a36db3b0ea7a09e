"""Built-in drive cycles (CSV). Installed as the package ``phev_cosim._cycles``."""
