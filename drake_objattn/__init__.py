"""Deep object-centric representations (Devin et al. 2018) in Drake."""

__version__ = "0.1.0"
