"""The output map ĥ: joint angles -> y_rel and its inverse Ĥ (paper SIII-B,
docs/methods.md#output-maps).

``encoding``: y_rel and back; ``mlp``: the network, its trainer and file format; ``tune``: the
Optuna study; ``metrics``: Table I's errors; ``fit``: the stage (:func:`fit_maps`).
"""

from dlonid.maps.encoding import decode, decode_outputs, encode, encoded_names, free_terminals
from dlonid.maps.mlp import MapNet, MLPRegressor, load_map, save_map

__all__ = ["MLPRegressor", "MapNet", "decode", "decode_outputs", "encode", "encoded_names",
           "free_terminals", "load_map", "save_map"]
