"""Foundations shared by every layer: exact numbers, sparse rational tensors, tensor
scalar backends, check results and the name -> factory registry.

Nothing here imports another rpgeom subpackage.
"""
