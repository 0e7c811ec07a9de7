#!/usr/bin/env python3
"""Writes the torch.save files in fixtures/ that the C++ tests read (run once with Debian's python3-torch;
the outputs are committed so the C++ tests need no Python):

  module_state_dict.pth   the state_dict of a small torch.nn module (an OrderedDict with _metadata, Parameters)
  wrapped_views.pth       {"model": tensors that view shared storages at offsets and strides, of several dtypes,
                           "epoch": 7, "optimizer": {...}}
  tiny_minkowski.pth      {"state_dict": the reference MinkUNet at widths (4, 4, 8, 8, 8, 8, 8, 4, 4), one block per stage, keys under
                           "module.trunk.0.", a head under "module.trunk.1.", "args": argparse.Namespace}

Every value is a closed-form function of its position, which the tests recompute.
    python3 make_python_fixtures.py fixtures/
"""
import argparse
import collections
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_minkunet import ReferenceMinkUNet  # noqa: E402


def fill(tensor, index):
    """Entry j of the index-th tensor: ((index * 131 + j * 7) mod 101) / 101 - 0.5 (or, for integers, index + 1)."""
    with torch.no_grad():
        if tensor.dtype.is_floating_point:
            j = torch.arange(tensor.numel(), dtype=torch.float64)
            tensor.copy_((((index * 131 + j * 7) % 101) / 101 - 0.5).reshape(tensor.shape).to(tensor.dtype))
        else:
            tensor.fill_(index + 1)


def main(out):
    os.makedirs(out, exist_ok=True)
    module = torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.BatchNorm1d(3))
    for i, t in enumerate(module.state_dict().values()):
        fill(t, i)
    torch.save(module.state_dict(), os.path.join(out, "module_state_dict.pth"))

    base = torch.arange(12, dtype=torch.float32)
    views = collections.OrderedDict()
    views["offset"] = base[2:5]                      # storage offset 2
    views["transposed"] = base.view(3, 4).t()        # strides (1, 4) over the same storage
    views["longs"] = torch.arange(5, dtype=torch.int64) - 2
    views["doubles"] = torch.linspace(-1, 1, 4, dtype=torch.float64)
    views["scalar"] = torch.tensor(3.25)
    torch.save({"model": views, "epoch": 7, "optimizer": {"state": {}, "param_groups": [{"lr": 0.1}]}},
               os.path.join(out, "wrapped_views.pth"))

    net = ReferenceMinkUNet(cs=(4, 4, 8, 8, 8, 8, 8, 4, 4), blocks=(1,) * 8)
    state = collections.OrderedDict()
    for i, (k, t) in enumerate(net.state_dict().items()):
        fill(t, i)
        state["module.trunk.0." + k] = t
    state["module.trunk.1.head.weight"] = torch.ones(2, 4)
    torch.save({"state_dict": state, "epoch": 3, "args": argparse.Namespace(lr=0.1, voxel=0.1)},
               os.path.join(out, "tiny_minkowski.pth"))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fixtures")
