"""The compiled loop of :func:`samplers.pmj02bn.generate_set` (numba, cached on disk).

Imported on first table generation only, so ``import samplers`` stays numpy-only.
"""

import numba
import numpy as np


@numba.njit(cache=True)
def occupy(occ, a, b, M):
    for kx in range(M + 1):
        occ[kx, ((a >> (M - kx)) << (M - kx)) | (b >> kx)] = True


@numba.njit(cache=True)
def occupancy(pts, count, M):
    NN = 1 << M
    occ = np.zeros((M + 1, NN), np.bool_)
    for t in range(count):
        occupy(occ, int(pts[t, 0] * NN), int(pts[t, 1] * NN), M)
    return occ


@numba.njit(cache=True)
def insert(head, nxt, pts, p):
    G = head.shape[0]
    cx = int(pts[p, 0] * G)
    cy = int(pts[p, 1] * G)
    nxt[p] = head[cx, cy]
    head[cx, cy] = p


@numba.njit(cache=True)
def place(pts, idx, i, j, q0x, q0y, q1x, q1y, nq, n, M, occ, jitter, pick, K, blue, head, nxt):
    # valid fine cells (2^-M x 2^-M) of the sub-quadrant(s): every elementary interval
    # of level M containing the cell is empty
    sub = (1 << M) // (2 * n)
    ca = np.empty(2 * sub * sub, np.int64)
    cb = np.empty(2 * sub * sub, np.int64)
    cq = np.empty(2 * sub * sub, np.int64)
    nc = 0
    for q in range(nq):
        xh = q0x if q == 0 else q1x
        yh = q0y if q == 0 else q1y
        for ua in range(sub):
            a = (2 * i + xh) * sub + ua
            if occ[M, a]:
                continue
            for ub in range(sub):
                b = (2 * j + yh) * sub + ub
                if occ[0, b]:
                    continue
                ok = True
                for kx in range(1, M):
                    if occ[kx, ((a >> (M - kx)) << (M - kx)) | (b >> kx)]:
                        ok = False
                        break
                if ok:
                    ca[nc] = a
                    cb[nc] = b
                    cq[nc] = q
                    nc += 1
    if nc == 0:
        return -1
    scale = 1.0 / (1 << M)
    if not blue:
        c = min(int(pick[idx] * nc), nc - 1)
        pts[idx, 0] = (ca[c] + jitter[idx, 0, 0]) * scale
        pts[idx, 1] = (cb[c] + jitter[idx, 0, 1]) * scale
        occupy(occ, ca[c], cb[c], M)
        insert(head, nxt, pts, idx)
        return cq[c]
    # best candidate: K candidates cycling over the valid cells, jittered inside; the one
    # whose nearest earlier sample (toroidal distance) is farthest wins
    best_d = -1.0
    best = 0
    bx = 0.0
    by = 0.0
    G = head.shape[0]
    h = 1.0 / G
    for t in range(K):
        c = t % nc
        x = (ca[c] + jitter[idx, t, 0]) * scale
        y = (cb[c] + jitter[idx, t, 1]) * scale
        dmin = 1e9
        gx = int(x * G)
        gy = int(y * G)
        # rings of buckets around the candidate's: after ring r every unseen sample is
        # at least r bucket widths away
        for r in range(G // 2 + 1):
            for ox in range(-r, r + 1):
                for oy in range(-r, r + 1):
                    if max(abs(ox), abs(oy)) != r:
                        continue
                    p = head[(gx + ox) % G, (gy + oy) % G]
                    while p >= 0:
                        dx = abs(pts[p, 0] - x)
                        dx = min(dx, 1.0 - dx)
                        dy = abs(pts[p, 1] - y)
                        dy = min(dy, 1.0 - dy)
                        d = dx * dx + dy * dy
                        dmin = min(dmin, d)
                        p = nxt[p]
            if dmin <= (r * h) ** 2:
                break
        if dmin > best_d:
            best_d = dmin
            best = c
            bx = x
            by = y
    pts[idx, 0] = bx
    pts[idx, 1] = by
    occupy(occ, ca[best], cb[best], M)
    insert(head, nxt, pts, idx)
    return cq[best]


@numba.njit(cache=True)
def run(pts, jitter, pick, log4, K, blue):
    total = pts.shape[0]
    N = 1
    k = 0
    other_x = np.zeros(total, np.int64)
    other_y = np.zeros(total, np.int64)
    G = 1
    while G * G * 2 < total:
        G *= 2  # ~2 samples per bucket at the end
    head = np.full((G, G), -1, np.int64)
    nxt = np.full(total, -1, np.int64)
    insert(head, nxt, pts, 0)
    while N < total:
        n = 1 << k
        M = k * 2 + 1  # 2N = 2^(2k+1)
        occ = occupancy(pts, N, M)
        for s in range(N):  # even step: diagonally opposite
            x = pts[s, 0] * n
            y = pts[s, 1] * n
            i = int(x)
            j = int(y)
            xh = int(2 * (x - i))
            yh = int(2 * (y - j))
            if place(pts, N + s, i, j, 1 - xh, 1 - yh, 0, 0, 1, n, M, occ, jitter, pick, K, blue, head, nxt) < 0:
                return N + s
        N *= 2
        M = k * 2 + 2  # 2N = 4^(k+1)
        occ = occupancy(pts, N, M)
        half = N // 2
        for s in range(half):  # odd step: the two empty sub-quadrants
            x = pts[s, 0] * n
            y = pts[s, 1] * n
            i = int(x)
            j = int(y)
            xh = int(2 * (x - i))
            yh = int(2 * (y - j))
            q = place(pts, N + s, i, j, 1 - xh, yh, xh, 1 - yh, 2, n, M, occ, jitter, pick, K, blue, head, nxt)
            if q < 0:
                return N + s
            other_x[s] = xh if q == 0 else 1 - xh
            other_y[s] = 1 - yh if q == 0 else yh
        for s in range(half):
            i = int(pts[s, 0] * n)
            j = int(pts[s, 1] * n)
            if (
                place(
                    pts,
                    N + half + s,
                    i,
                    j,
                    other_x[s],
                    other_y[s],
                    0,
                    0,
                    1,
                    n,
                    M,
                    occ,
                    jitter,
                    pick,
                    K,
                    blue,
                    head,
                    nxt,
                )
                < 0
            ):
                return N + half + s
        N *= 2
        k += 1
    return -1
