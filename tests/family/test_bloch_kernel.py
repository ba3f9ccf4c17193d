"""The compiled Bloch-form kernel of the two-channel family bound against a numpy oracle, bit for bit.

The oracle is the vectorized numpy evaluation the kernel replaced (the same outward-rounded interval
arithmetic, written with np.minimum/np.maximum over whole arrays): equal floats mean the same proof,
whatever CPU the kernel was compiled for (tools/verdict_backends.sh runs this file under AVX2 and
Sandybridge too).
"""

import numpy as np
import pytest

from higs_cli.family import bound
from higs_cli.family import interval as iv


def _oracle(per_mode, tau, wi, boxes):
    x0, x1 = boxes[:, None, 0, 0], boxes[:, None, 0, 1]
    y0, y1 = boxes[:, None, 1, 0], boxes[:, None, 1, 1]
    z0, z1 = boxes[:, None, 2, 0], boxes[:, None, 2, 1]
    p0, p1 = iv.down(1.0 + x0), iv.up(1.0 + x1)
    m0, m1 = iv.down(1.0 - x1), iv.up(1.0 - x0)
    total = iv.down(0.5 * iv.down(np.minimum(p0 * tau[0], p1 * tau[0]) + np.minimum(m0 * tau[1], m1 * tau[1])))[:, 0]
    args = []
    for ent in per_mode:
        h0 = ent[0, 0][0][0][wi]
        k0 = ent[1, 1][0][0][wi]
        r0, r1 = (x[wi] for x in ent[0, 1][0])
        i0, i1 = (x[wi] for x in ent[0, 1][1])
        a = iv.down(np.minimum(p0 * h0, p1 * h0))
        b = iv.down(np.minimum(m0 * k0, m1 * k0))
        c = iv.down(np.minimum(np.minimum(y0 * r0, y0 * r1), np.minimum(y1 * r0, y1 * r1)))
        q = iv.down(iv.down(0.5 * iv.down(a + b)) + c)
        q = iv.down(q - iv.up(np.maximum(np.maximum(z0 * i0, z0 * i1), np.maximum(z1 * i0, z1 * i1))))
        j = np.argmin(q, axis=1)
        args.append(j)
        total = iv.down(total + q[np.arange(j.size), j])
    return total, args


def _entries(rng, nw, nsubs, offset):
    per_mode = []
    for ns in nsubs:
        ent = {}
        for kk in [(0, 0), (1, 1), (0, 1)]:
            lo = rng.normal(size=(nw, ns)) + (offset if kk != (0, 1) else 0.0)
            lo2 = 0.3 * rng.normal(size=(nw, ns))
            ent[kk] = ((lo, lo + rng.random((nw, ns))), (lo2, lo2 + 0.1 * rng.random((nw, ns))))
        per_mode.append(ent)
    return per_mode


@pytest.mark.parametrize("seed,offset", [(0, 0.0), (1, 2.0), (2, 2.5), (3, -1.0)])
def test_kernel_equals_numpy_oracle_bit_for_bit(seed, offset):
    rng = np.random.default_rng(seed)
    nw = 9
    per_mode = _entries(rng, nw, (4, 16), offset)
    tau = np.array([0.7, 0.5]) * (1 + seed)
    stacked = bound._stack_entries(per_mode)
    e = np.array([[-1.0, 0.0], [0.0, 1.0]])
    octants = np.array([[e[i], e[j], e[k]] for i in range(2) for j in range(2) for k in range(2)])
    wi, boxes = np.repeat(np.arange(nw), 8), np.tile(octants, (nw, 1, 1))
    positive = 0
    for _level in range(4):  # the refined r-boxes, as the bound makes them
        want, want_args = _oracle(per_mode, tau, wi, boxes)
        got = bound._bloch_eval(stacked, tau, wi, boxes)
        got_args = bound._bloch_args(stacked, tau, wi, boxes)
        assert np.array_equal(want, got)
        for a, b in zip(want_args, got_args):
            assert np.array_equal(a, b)
        positive += int(np.sum(got > 0))
        wi, boxes = bound._split_boxes(wi, boxes)
    if offset > 0:
        assert positive > 0  # the comparison covers boxes that prove, not only failing ones


def test_infinite_entries_never_prove():
    """An unbounded entry (a mode term's interval containing a pole) makes its frequency interval fail,
    whatever the other entries are."""
    rng = np.random.default_rng(5)
    per_mode = _entries(rng, 3, (4, 4), 5.0)
    per_mode[1][0, 1][0][0][1, 2] = -np.inf
    stacked = bound._stack_entries(per_mode)
    boxes = np.tile(np.array([[[0.0, 0.1], [0.0, 0.1], [0.9, 1.0]]]), (3, 1, 1))
    got = bound._bloch_eval(stacked, np.array([1.0, 1.0]), np.arange(3), boxes)
    assert got[1] == -np.inf and np.all(np.isfinite(got[[0, 2]]))
    want, _ = _oracle(per_mode, np.array([1.0, 1.0]), np.array([0, 2]), boxes[[0, 2]])
    assert np.array_equal(got[[0, 2]], want)
