"""The formfind catalogue of benchmark structures (spec files, shipped as package data ``formfind.catalogue``)."""
