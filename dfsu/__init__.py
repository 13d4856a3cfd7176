"""DFSU: the paper's functional-area detector (selective-search proposals, a CNN over regions,
hard-negative mining) and its evaluation, on `kitchen_sim` datasets."""

__version__ = "0.1.0"
