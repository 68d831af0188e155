#!/usr/bin/env python3
"""Build the 3D mean face (68 iBUG landmarks) used by the EPnP head-pose solver.

Method (rigid affine structure-from-motion, Tomasi & Kanade 1992):
  1. Read the 2D landmarks of every training face (iBUG .pts, 1-indexed -> subtract 1) and add a
     mirrored copy of each face (x -> -x with the left/right index permutation), so that the data
     set is left/right balanced and the reconstruction comes out (nearly) symmetric.
  2. Centre each shape and scale it to unit RMS radius, so big faces do not dominate the SVD.
  3. Stack into a 2F x 68 matrix W, take the rank-3 SVD W ~ M S (M: 2F x 3 affine cameras,
     S: 3 x 68 affine shape).
  4. Metric upgrade: find L = Q Q^T (symmetric 3x3) such that each frame's two camera rows are
     orthogonal with equal norm (scaled orthography): m1 L m1 = m2 L m2, m1 L m2 = 0,
     linear least squares in the 6 entries of L (null vector by SVD). Then M <- M Q, S <- Q^-1 S.
  5. Fix the reflection ambiguity (the depth-inverted face explains the images equally well):
     the nose tip (30) must be closer to the camera than the outer eye corners (36, 45).
  6. Robustness: faces (with their mirror) whose scaled-orthographic residual is an outlier are
     dropped and steps 3-5 rerun (expressions, bad annotations, strong perspective).
  7. Object frame: rotate the shape so that the mean camera rotation of the training faces is the
     identity in three.js convention (+x = subject's left, +y up, +z out of the face toward the
     viewer). Mirroring makes the mean yaw and roll zero; "zero pitch" is thus the average pitch
     at which 300-W faces were photographed (close to a person looking into the camera).
  8. Symmetrise exactly (average with the mirrored shape), centre on the centroid of the 68
     points, and scale so that the outer-eye-corner distance (36-45) is 93 mm.

The input data (300-W: AFW, HELEN, LFPW re-annotated by iBUG) is for research use only. Only the
derived 204 numbers are written to the repository; never copy the data files into it.

Usage: python3 models/tools/build_mean_face3d.py [--data DIR] [--out FILE]
Requires numpy only.
"""
import argparse
import glob
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEFAULT_DATA = os.path.normpath(os.path.join(REPO, "..", "shared", "data", "landmarks", "train"))
DEFAULT_OUT = os.path.join(REPO, "wasm", "src", "mean_face3d.inc")

# Outer-eye-corner (exocanthion-exocanthion, "biocular width") distance in mm. Approximate adult
# value: Farkas' craniofacial norms (L.G. Farkas, "Anthropometry of the Head and Face", 2nd ed.,
# 1994) give ex-ex roughly 86-97 mm depending on sex and population; 93 mm is a round
# mid-to-upper value. Only the absolute scale of the head-pose translation depends on it.
EYE_CORNER_MM = 93.0
# Affine factorisation pins depth down only weakly (2D landmarks, sliding jaw contour), and the raw
# result is shallow: nose tip 22 mm in front of the eye corners, where anthropometry says 28-40 mm.
# Depth is therefore scaled by DEPTH_SCALE, calibrated so that EPnP on our tracker's landmarks
# gives the same yaw and pitch as MediaPipe's metric canonical face model on the AU training clips
# (1,916 frames, teacher poses from models/au/build_dataset.py). Regression slope of our angle on
# MediaPipe's, by scale: 1.0 -> yaw 1.66 / pitch 1.26; 1.5 -> 1.23 / 1.10; 1.75 -> 1.07 / 1.01;
# 2.0 -> 0.93 / 0.94. Yaw mean absolute difference: 4.4 deg at 1.0, 1.3 deg at 1.75.
DEPTH_SCALE = 1.75
N_POINTS = 68
REJECT_ITERATIONS = 3


def mirror_permutation():
    """perm[i] = index of the landmark that becomes landmark i after a horizontal flip."""
    perm = list(range(N_POINTS))
    pairs = []
    pairs += [(i, 16 - i) for i in range(0, 17)]          # jaw 0..16 reversed
    pairs += [(i, 43 - i) for i in range(17, 27)]         # brows 17..21 <-> 26..22
    pairs += [(i, 66 - i) for i in range(31, 36)]         # nose base 31..35 reversed (27..30 stay)
    eyes = {36: 45, 37: 44, 38: 43, 39: 42, 40: 47, 41: 46}
    pairs += list(eyes.items()) + [(b, a) for a, b in eyes.items()]
    pairs += [(i, 102 - i) for i in range(48, 55)]        # outer lip 48..54 reversed
    pairs += [(i, 114 - i) for i in range(55, 60)]        # outer lip 55..59 reversed
    pairs += [(i, 124 - i) for i in range(60, 65)]        # inner lip 60..64 reversed
    pairs += [(i, 132 - i) for i in range(65, 68)]        # inner lip 65..67 reversed
    for a, b in pairs:
        perm[a] = b
    perm = np.array(perm)
    assert np.all(perm[perm] == np.arange(N_POINTS)), "mirror permutation must be an involution"
    return perm


PERM = mirror_permutation()


def read_pts(path):
    """iBUG .pts: header, '{', 68 lines 'x y' (1-indexed pixels), '}'. Returns 68x2, 0-indexed."""
    with open(path) as f:
        lines = [l.strip() for l in f]
    start = lines.index("{") + 1
    pts = np.array([[float(v) for v in l.split()[:2]] for l in lines[start:start + N_POINTS]])
    if pts.shape != (N_POINTS, 2):
        raise ValueError(f"{path}: expected {N_POINTS} points")
    return pts - 1.0


def mirrored(shape):
    """Horizontal flip with the left/right relabelling: a valid face of the mirrored person."""
    flipped = shape.copy()
    flipped[:, 0] = -flipped[:, 0]
    return flipped[PERM]


def normalise(shape):
    """Centre and scale to unit RMS radius, so every face weighs the same in the factorisation."""
    c = shape - shape.mean(axis=0)
    return c / np.sqrt((c ** 2).sum(axis=1).mean())


def metric_upgrade(M):
    """Solve for L = Q Q^T from the scaled-orthographic constraints; return Q (3x3)."""
    def coeffs(a, b):  # a^T L b as a linear form in (L00, L01, L02, L11, L12, L22)
        return np.stack([a[:, 0] * b[:, 0], a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0],
                         a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0], a[:, 1] * b[:, 1],
                         a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1], a[:, 2] * b[:, 2]], axis=1)
    m1, m2 = M[0::2], M[1::2]
    A = np.vstack([coeffs(m1, m1) - coeffs(m2, m2), coeffs(m1, m2)])
    l = np.linalg.svd(A)[2][-1]  # homogeneous least squares: smallest right singular vector
    L = np.array([[l[0], l[1], l[2]], [l[1], l[3], l[4]], [l[2], l[4], l[5]]])
    w, V = np.linalg.eigh(L)
    if w.sum() < 0:  # the null vector's sign is arbitrary
        w = -w
    if np.any(w <= 0):
        print(f"warning: metric upgrade not positive definite ({w}); clipping", file=sys.stderr)
        w = np.maximum(w, 1e-6 * w.max())
    return V @ np.diag(np.sqrt(w))


def frame_rotations(M):
    """Per frame: nearest scaled rotation to the 2x3 affine camera. Returns (R: Fx3x3, s: F)."""
    F = M.shape[0] // 2
    R = np.zeros((F, 3, 3))
    s = np.zeros(F)
    for f in range(F):
        A = M[2 * f:2 * f + 2]
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        rows = U @ Vt                      # orthonormal rows closest to A
        s[f] = sv.mean()
        # rows are camera x (image right) and y (image down); z = x cross y looks away from the camera
        R[f] = np.vstack([rows, np.cross(rows[0], rows[1])])
    return R, s


def factorise(shapes):
    """Rigid affine SfM of normalised shapes (F x 68 x 2). Returns S (3x68), R (Fx3x3), s (F)."""
    W = np.concatenate([sh.T for sh in shapes], axis=0)    # 2F x 68, rows x_f, y_f
    U, sv, Vt = np.linalg.svd(W, full_matrices=False)
    M = U[:, :3] * sv[:3]
    S = Vt[:3]
    Q = metric_upgrade(M)
    M, S = M @ Q, np.linalg.solve(Q, S)
    R, s = frame_rotations(M)
    # Reflection: the nose tip must be nearer the camera (smaller camera z) than the eye corners.
    rel = S[:, 30] - 0.5 * (S[:, 36] + S[:, 45])
    if np.median(R[:, 2, :] @ rel) > 0:
        D = np.diag([1.0, 1.0, -1.0])
        M, S = M @ D, D @ S
        R, s = frame_rotations(M)
    return S, R, s


def residuals(shapes, S, R, s):
    """RMS residual (in units of face RMS radius) of each frame under its scaled-orthographic fit."""
    proj = s[:, None, None] * np.einsum("fij,jn->fin", R[:, :2, :], S)   # F x 2 x 68
    return np.sqrt(((proj - shapes.transpose(0, 2, 1)) ** 2).sum(axis=1).mean(axis=1))


def rotation_to_euler_ypr(R3):
    """R3 = Ry(yaw) Rx(theta_x) Rz(roll); returns degrees (yaw, pitch=-theta_x, roll)."""
    yaw = np.degrees(np.arctan2(R3[..., 0, 2], R3[..., 2, 2]))
    tx = np.degrees(np.arcsin(np.clip(-R3[..., 1, 2], -1, 1)))
    roll = np.degrees(np.arctan2(R3[..., 1, 0], R3[..., 1, 1]))
    return yaw, -tx, roll


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DEFAULT_DATA, help="directory of iBUG .pts files")
    ap.add_argument("--out", default=DEFAULT_OUT, help="output C++ initializer file")
    args = ap.parse_args()

    files = sorted(glob.glob(os.path.join(args.data, "*.pts")))
    if not files:
        sys.exit(f"no .pts files in {args.data}")
    originals = [read_pts(p) for p in files]
    # shapes[2k] is face k, shapes[2k+1] its mirror: they are kept or rejected together.
    shapes = np.array([normalise(x) for o in originals for x in (o, mirrored(o))])
    n_faces = len(originals)
    print(f"faces: {n_faces} (+{n_faces} mirrored) from {args.data}")

    keep = np.ones(n_faces, dtype=bool)
    for it in range(REJECT_ITERATIONS + 1):
        frames = np.repeat(keep, 2)
        S, R, s = factorise(shapes[frames])
        # Score every face (also previously rejected ones) against the current model.
        Rall, sall = np.zeros((2 * n_faces, 3, 3)), np.zeros(2 * n_faces)
        Rall[frames], sall[frames] = R, s
        for f in np.where(~frames)[0]:   # fit rejected faces by linear affine camera + projection
            A = shapes[f].T @ np.linalg.pinv(S)
            U, sv, Vt = np.linalg.svd(A, full_matrices=False)
            rows = U @ Vt
            Rall[f] = np.vstack([rows, np.cross(rows[0], rows[1])])
            sall[f] = sv.mean()
        res_all = residuals(shapes, S, Rall, sall)
        face_res = np.maximum(res_all[0::2], res_all[1::2])
        med = np.median(face_res[keep])
        mad = 1.4826 * np.median(np.abs(face_res[keep] - med))
        print(f"iteration {it}: faces used {keep.sum()}, residual median {med:.4f} "
              f"mean {face_res[keep].mean():.4f} (units of face RMS radius)")
        if it == REJECT_ITERATIONS:
            break
        keep = face_res <= med + 3.0 * mad

    # Object frame: make the mean camera rotation (three.js convention) the identity.
    C = np.diag([1.0, -1.0, -1.0])
    R3 = np.einsum("ij,fjk->fik", C, R)           # object -> three.js camera, per frame
    U, _, Vt = np.linalg.svd(R3.mean(axis=0))
    Rbar = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    S = Rbar @ S
    yaw, pitch, roll = rotation_to_euler_ypr(np.einsum("fij,kj->fik", R3, Rbar))
    print(f"training-face poses in the final frame: |yaw| median {np.median(np.abs(yaw)):.1f} deg, "
          f"max {np.abs(yaw).max():.1f}; pitch std {pitch.std():.1f} deg; roll std {roll.std():.1f} deg")

    # Exact left/right symmetry; centre on the centroid; metric scale.
    F = np.diag([-1.0, 1.0, 1.0])
    S *= EYE_CORNER_MM / np.linalg.norm(S[:, 45] - S[:, 36])
    asym = np.sqrt(((S - F @ S[:, PERM]) ** 2).sum(axis=0).mean()) / 2   # RMS, mm
    S = 0.5 * (S + F @ S[:, PERM])
    S -= S.mean(axis=1, keepdims=True)
    S *= EYE_CORNER_MM / np.linalg.norm(S[:, 45] - S[:, 36])
    S[2] *= DEPTH_SCALE  # see DEPTH_SCALE: calibrated against MediaPipe's metric face
    P = np.round(S.T, 3) + 0.0  # 68 x 3, mm; rounded as written, "+ 0.0" turns -0 into 0

    # Sanity: the frame must be +x subject's left, +y up, +z toward the viewer.
    assert P[45, 0] > P[36, 0], "+x must be the subject's left (landmark 45 is the left eye corner)"
    assert P[19, 1] > P[57, 1], "+y must be up (brows above the mouth)"
    eye_mid = 0.5 * (P[36] + P[45])
    assert P[30, 2] > eye_mid[2], "+z must point out of the face (nose tip in front of the eyes)"
    print(f"RMS left/right asymmetry removed by symmetrising: {asym:.2f} mm")
    print(f"nose tip (30) depth in front of outer eye corners (36,45): {P[30, 2] - eye_mid[2]:.1f} mm")
    print(f"nose tip depth in front of jaw corners (0,16): {P[30, 2] - 0.5 * (P[0, 2] + P[16, 2]):.1f} mm")
    print(f"face width jaw 0-16: {np.linalg.norm(P[16] - P[0]):.1f} mm; "
          f"eye corners 36-45: {np.linalg.norm(P[45] - P[36]):.1f} mm; "
          f"mouth corners 48-54: {np.linalg.norm(P[54] - P[48]):.1f} mm")
    print(f"face height nose bridge (27) to chin (8): {np.linalg.norm(P[27] - P[8]):.1f} mm; "
          f"chin depth vs eye corners: {P[8, 2] - eye_mid[2]:.1f} mm")
    # Normal of the plane through the eye corners and the mouth-corner midpoint (x cross up = +z).
    n = np.cross(P[45] - P[36], eye_mid - 0.5 * (P[48] + P[54]))
    print(f"eye/mouth-corner plane normal tilt from +z: {np.degrees(np.arctan2(n[1], n[2])):.1f} deg "
          f"(positive = normal points upward)")

    write_inc(args.out, P, keep.sum(), n_faces)
    print(f"wrote {args.out}")


def write_inc(path, P, used, total):
    lines = [
        "// Generated by models/tools/build_mean_face3d.py -- do not edit by hand.",
        "// 3D mean face of the 68 iBUG landmarks (0-indexed iBUG order), millimetres.",
        "// Frame: +x = subject's left (viewer's right), +y = up, +z = out of the face toward the viewer;",
        "// origin = centroid of the 68 points; outer eye corners (36-45) 93 mm apart; left/right symmetric.",
        f"// Recovered by rigid affine structure-from-motion (Tomasi-Kanade factorisation with metric",
        f"// upgrade) from the 2D landmarks of {used} of {total} 300-W training faces (iBUG annotations",
        "// of AFW/HELEN/LFPW) plus their mirror images; depth (z) scaled by DEPTH_SCALE (calibrated",
        "// against MediaPipe's metric face, see the script). Derived from 300-W landmarks: research use only.",
        "{",
    ]
    for i, (x, y, z) in enumerate(P):
        lines.append(f"    {x:9.3f}f, {y:9.3f}f, {z:9.3f}f,  // {i}")
    lines.append("}")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
