"""Compares the pixels of every EXR under DIR_A with the same file under DIR_B (NaN equals
NaN). Usage: tests/mitsuba/.venv/bin/python tools/compare_exr.py DIR_A DIR_B"""
import sys, glob, os
os.environ.setdefault('DRJIT_LIBLLVM_PATH', '/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1')
import numpy as np
import mitsuba as mi
mi.set_variant('scalar_rgb')
a_dir, b_dir = sys.argv[1], sys.argv[2]
bad = 0; n = 0
for a in sorted(glob.glob(a_dir + '/**/*.exr', recursive=True)):
    rel = os.path.relpath(a, a_dir); b = os.path.join(b_dir, rel)
    x = np.array(mi.Bitmap(a), copy=False).astype(np.float64); y = np.array(mi.Bitmap(b), copy=False).astype(np.float64)
    n += 1
    if x.shape != y.shape: print(rel, 'SHAPE', x.shape, y.shape); bad += 1; continue
    same = (x == y) | (np.isnan(x) & np.isnan(y))
    if not same.all():
        bad += 1
        d = np.abs(x - y); d[np.isnan(d)] = np.inf
        print(rel, 'differs in', (~same).sum(), 'values of', x.size, 'max', np.nanmax(d[~same]))
print(f'{n} EXR files compared, {bad} differ')
