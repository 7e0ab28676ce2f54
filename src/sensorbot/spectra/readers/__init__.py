"""Readers of spectral files (registry ``reader``) and dataset loaders (registry ``dataset``), seed §3.5.2.

One module per format or dataset; every module here is imported on the first registry lookup.
"""
