#!/usr/bin/env python3
"""The reference MinkUNet's module tree (SegContrast models/minkunet.py, identical in PSA-SSL
models/trunks/minkunet.py apart from its 4 input channels) rebuilt with stand-ins for the three MinkowskiEngine
modules it uses, so that its state_dict keys and shapes can be listed without MinkowskiEngine or CUDA.

The stand-ins hold exactly the tensors the real modules register:
  MinkowskiConvolution / MinkowskiConvolutionTranspose (bias=False, the default): `kernel`, shaped
      [kernel_volume, in, out], or [in, out] when the kernel volume is 1 and the stride 1;
  MinkowskiBatchNorm: a torch.nn.BatchNorm1d called `bn`;
  MinkowskiReLU: nothing.

Run as a script it prints "key<TAB>shape" lines (reference_minkunet_state_dict.txt is its output for the default
4 input channels and widths):  python3 reference_minkunet.py > reference_minkunet_state_dict.txt
"""
import sys

import torch
from torch import nn


class Conv(nn.Module):
    def __init__(self, inc, outc, ks, stride=1):
        super().__init__()
        volume = ks ** 3
        shape = (inc, outc) if volume == 1 and stride == 1 else (volume, inc, outc)
        self.kernel = nn.Parameter(torch.zeros(shape))


class BatchNorm(nn.Module):
    def __init__(self, channels):
        super().__init__()
        self.bn = nn.BatchNorm1d(channels)


def conv_bn(inc, outc, ks, stride):
    """BasicConvolutionBlock / BasicDeconvolutionBlock: net = (conv, bn, relu)."""
    block = nn.Module()
    block.net = nn.Sequential(Conv(inc, outc, ks, stride), BatchNorm(outc), nn.ReLU())
    return block


def residual(inc, outc):
    """ResidualBlock: net = (conv3, bn, relu, conv3, bn); downsample = (conv1, bn) when the width changes."""
    block = nn.Module()
    block.net = nn.Sequential(Conv(inc, outc, 3), BatchNorm(outc), nn.ReLU(), Conv(outc, outc, 3), BatchNorm(outc))
    block.downsample = nn.Sequential() if inc == outc else nn.Sequential(Conv(inc, outc, 1), BatchNorm(outc))
    return block


class ReferenceMinkUNet(nn.Module):
    def __init__(self, in_channels=4, cs=(32, 32, 64, 128, 256, 256, 128, 96, 96), blocks=(2,) * 8):
        super().__init__()
        self.stem = nn.Sequential(Conv(in_channels, cs[0], 3), BatchNorm(cs[0]), nn.ReLU(),
                                  Conv(cs[0], cs[0], 3), BatchNorm(cs[0]), nn.ReLU())
        channels = cs[0]
        for i in range(1, 5):
            layers = [conv_bn(channels, channels, 2, 2)]
            for _ in range(blocks[i - 1]):
                layers.append(residual(channels, cs[i]))
                channels = cs[i]
            setattr(self, f"stage{i}", nn.Sequential(*layers))
        for i in range(1, 5):
            out, skip = cs[4 + i], cs[4 - i]
            up = conv_bn(channels, out, 2, 2)
            layers = []
            channels = out + skip
            for _ in range(blocks[3 + i]):
                layers.append(residual(channels, out))
                channels = out
            setattr(self, f"up{i}", nn.ModuleList([up, nn.Sequential(*layers)]))


def main():
    for key, tensor in ReferenceMinkUNet().state_dict().items():
        sys.stdout.write(f"{key}\t{list(tensor.shape)}\n")


if __name__ == "__main__":
    main()
