"""Studies: the experiments, benchmarks and figure scripts behind doc/, apart from the product.

Each module is runnable (``python -m studies.NAME --help``) and imports only the packages' public
API; no package module imports from here. The figures each study prints are in the doc/ page
that names its command.
"""
