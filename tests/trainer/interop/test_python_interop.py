#!/usr/bin/env python3
"""The Python side of psa-export (docs/interop.md), with Debian's python3-torch:

1. torch.load reads the exported file as a plain dict; its keys and shapes are those of the reference MinkUNet
   (reference_minkunet_state_dict.txt), with the prefix and wrapper asked for;
2. every exported tensor equals ours (the native export) after the documented permutation, implemented here
   from the documentation, not from our C++;
3. a sparse 3^3 convolution and a 2^3 stride-2 convolution written here in MinkowskiEngine's convention (output u
   reads input u + offset_i, offsets enumerated first coordinate fastest) reproduce our engine's outputs from the
   exported kernels, for (x, y, z) and for (z, y, x) loader coordinates;
4. a state_dict re-saved by Python (an OrderedDict, as load_state_dict users write) comes back into a
   backbone.pt bit for bit.
Exit 77 (skipped) when torch cannot be imported.
"""
import argparse
import collections
import os
import subprocess
import sys
import tempfile

try:
    import torch
except ImportError:
    print("skipped: python3-torch is not installed (scripts/setup.sh installs it)")
    sys.exit(77)


def run(*args):
    result = subprocess.run(list(args), capture_output=True, text=True)
    if result.returncode != 0:
        raise AssertionError(f"{' '.join(args)} exited {result.returncode}: {result.stderr}")
    return result.stdout


def reference_keys(fixture):
    rows = []
    with open(fixture) as f:
        for line in f:
            key, shape = line.rstrip("\n").split("\t")
            rows.append((key, shape))
    return rows


def shape_text(t):
    return "[" + ", ".join(str(s) for s in t.shape) + "]"


def native_name(reference_key):
    """Our module path of a reference key (docs/interop.md, the mapping table)."""
    parts = reference_key.split(".")
    tensor = parts[-1]
    if tensor == "kernel":
        unit, leaf = parts[:-1], "conv.weight"
    else:  # <module>.bn.<tensor>
        unit, leaf = parts[:-2], "bn." + tensor
    head = unit[0]
    if head == "stem":
        name = {"0": "stem1", "1": "stem1", "3": "stem2", "4": "stem2"}[unit[1]]
    elif head.startswith("stage"):
        i, block = head[5:], int(unit[1])
        if block == 0:
            name = f"down{i}"
        else:
            sub = unit[3]
            name = f"down{i}_block{block}." + residual_unit(unit[2], sub)
    else:  # up<i>.0.net.<j> or up<i>.1.<b>.(net|downsample).<j>
        i = head[2:]
        if unit[1] == "0":
            name = f"up{i}"
        else:
            name = f"up{i}_block{int(unit[2]) + 1}." + residual_unit(unit[3], unit[4])
    return name + "." + leaf


def residual_unit(part, index):
    if part == "net":
        return "conv1" if index in ("0", "1") else "conv2"
    return "shortcut"


def to_reference(native, axes):
    """Our kernel [K^3, in, out] (offset (kx*K + ky)*K + kz) in MinkowskiEngine's layout for a loader with `axes`."""
    if native.dim() != 3:
        return native
    k = round(native.shape[0] ** (1 / 3))
    if k == 1:
        return native[0]
    if axes == "zyx":
        return native
    return native.reshape(k, k, k, native.shape[1], native.shape[2]).permute(2, 1, 0, 3, 4).reshape(native.shape)


def minkowski_conv(coords, feats, kernel, ks, out_coords, tensor_stride):
    """out[u] = sum_i feats[u + offset_i] @ kernel[i], offsets enumerated with the first coordinate fastest: for odd
    ks -(ks//2)..ks//2, for even ks 0..ks-1, in units of the input tensor stride (MinkowskiEngine's kernel_region)."""
    span = range(-(ks // 2), ks // 2 + 1) if ks % 2 else range(ks)
    offsets = [(a, b, c) for c in span for b in span for a in span]
    row = {tuple(int(v) for v in coords[n]): n for n in range(coords.shape[0])}
    out = torch.zeros(out_coords.shape[0], kernel.shape[2], dtype=torch.float64)
    for m in range(out_coords.shape[0]):
        u = [int(v) for v in out_coords[m]]
        for i, (a, b, c) in enumerate(offsets):
            n = row.get((u[0] + a * tensor_stride, u[1] + b * tensor_stride, u[2] + c * tensor_stride))
            if n is not None:
                out[m] += feats[n].double() @ kernel[i].double()
    return out


def check_close(name, ours, reference, tol=1e-5):
    err = (ours.double() - reference).abs().max().item()
    scale = max(1.0, reference.abs().max().item())
    print(f"{name}: max |difference| {err:.3g} (values up to {scale:.3g})")
    assert err <= tol * scale, f"{name}: max difference {err} exceeds {tol} x {scale}"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--export", required=True)
    p.add_argument("--probe", required=True)
    p.add_argument("--fixture", required=True)
    a = p.parse_args()
    expected = reference_keys(a.fixture)

    with tempfile.TemporaryDirectory() as tmp:
        run(a.probe, tmp)
        backbone = os.path.join(tmp, "backbone.pt")
        mink, bare, native, zyx = (os.path.join(tmp, n) for n in ("mink.pth", "bare.pth", "native.pth", "zyx.pth"))
        run(a.export, "-q", backbone, mink)
        run(a.export, "-q", backbone, bare, "--wrap", "none", "--prefix", "module.trunk.0.")
        run(a.export, "-q", backbone, native, "--layout", "native")
        run(a.export, "-q", backbone, zyx, "--axes", "zyx")

        # 1. Plain dicts with the reference keys and shapes.
        loaded = torch.load(mink)
        assert type(loaded) is dict and list(loaded) == ["model"], f"wrapper: {type(loaded)} {list(loaded)[:3]}"
        state = loaded["model"]
        assert type(state) is dict
        got = [(k, shape_text(v)) for k, v in state.items()]
        assert all(isinstance(v, torch.Tensor) for v in state.values())
        assert got == expected, f"keys/shapes differ: first difference {next((g, e) for g, e in zip(got, expected) if g != e)}"
        print(f"key set and shapes: {len(got)} entries equal the reference fixture")
        bare_state = torch.load(bare)
        assert list(bare_state) == ["module.trunk.0." + k for k, _ in expected], "prefix/bare export"

        # 2. Tensors equal ours after the documented permutation.
        ours = torch.load(native)["model"]
        zyx_state = torch.load(zyx)["model"]
        for key, value in state.items():
            if key.endswith("num_batches_tracked"):
                assert value.dtype == torch.int64 and value.dim() == 0
                continue
            reference = to_reference(ours[native_name(key)], "xyz")
            assert torch.equal(value, reference), f"{key} differs from {native_name(key)} permuted"
            assert torch.equal(zyx_state[key], to_reference(ours[native_name(key)], "zyx")), key
        print(f"tensors: all {len(ours)} of ours equal the exported ones after the permutation")

        # 3. Our engine's convolutions, recomputed in MinkowskiEngine's convention from the exported kernels.
        conv = torch.load(os.path.join(tmp, "conv.pth"))
        coords, feats = conv["coordinates"], conv["features"]
        stem = minkowski_conv(coords, feats, state["stem.0.kernel"], 3, coords, 1)
        check_close("3^3 convolution, (x, y, z) coordinates", conv["stem_out"], stem)
        stem_zyx = minkowski_conv(coords.flip(1), feats, zyx_state["stem.0.kernel"], 3, coords.flip(1), 1)
        check_close("3^3 convolution, (z, y, x) coordinates", conv["stem_out"], stem_zyx)
        # MinkowskiEngine keeps strided coordinates in stride-1 units: our coarse voxel c is its 2c.
        down = minkowski_conv(coords, conv["down_in"], state["stage1.0.net.0.kernel"], 2, 2 * conv["coarse_coordinates"], 1)
        check_close("2^3 stride-2 convolution", conv["down_out"], down)

        # 4. A Python-side re-save comes back bit for bit.
        resaved, back, back_native = (os.path.join(tmp, n) for n in ("resaved.pth", "back.pt", "back_native.pth"))
        torch.save({"state_dict": collections.OrderedDict(("module." + k, v.clone()) for k, v in state.items()), "epoch": 1}, resaved)
        run(a.export, "-q", resaved, back, "--layout", "backbone")
        run(a.export, "-q", back, back_native, "--layout", "native")
        again = torch.load(back_native)["model"]
        assert list(again) == list(ours) and all(torch.equal(again[k], ours[k]) for k in ours), "re-saved round trip"
        print("round trip through a Python re-save: bit-identical")
    print("test_python_interop: passed")


if __name__ == "__main__":
    main()
