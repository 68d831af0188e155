// The data layout of the C ABI (capi.cpp), defined once. Everything a caller must agree on with
// the core is here, as X-macro lists: the result array of au_tracker_result(), the out array of
// au_solve_pose(), the option keys of au_tracker_set_option(), the `mode` values and the return
// codes. capi.cpp writes through these definitions, and au_abi_json() reports them at run time, so
// JavaScript (web/src/core.js coreAbi) and Python (models/au/tracker.py abi) read the layout from
// the very binary they loaded instead of copying offsets. Native C++ callers include this header.
//
// Changing a list changes the ABI: bump kVersion (JS and Python refuse a version they do not know).
// Offsets are not written anywhere: each field follows the previous one.
#pragma once

// au_tracker_result(): X(name, length in floats), in memory order.
#define AU_RESULT_FIELDS(X)                                                    \
  X(face, 1)              /* 1 = a face was found, 0 = none */                 \
  X(mode, 1)              /* index into AU_MODES */                            \
  X(confidence, 1)        /* 0..1 */                                           \
  X(box, 4)               /* x, y, w, h of the landmarks, pixels */            \
  X(landmarks, 136)       /* 68 x (x, y) interleaved, pixels, iBUG order */    \
  X(quaternion, 4)        /* x, y, z, w (three.js convention, epnp.hpp) */     \
  X(yawPitchRoll, 3)      /* degrees */                                        \
  X(translation, 3)       /* millimetres, three.js camera frame */             \
  X(reprojectionError, 1) /* RMS pixels */                                     \
  X(poseOk, 1)            /* 1 = the pose was solved */

// au_solve_pose()'s `out`: X(name, length in floats), in memory order.
#define AU_POSE_FIELDS(X) X(quaternion, 4) X(yawPitchRoll, 3) X(translation, 3) X(reprojectionError, 1)

// au_tracker_set_option() keys: X(name), numbered 0, 1, ... in this order (append only).
#define AU_OPTIONS(X)     \
  X(acquireThreshold)     \
  X(keepThreshold)        \
  X(minEyeDistance)       \
  X(detectorMaxInputSide) \
  X(detectorMinNeighbors) \
  X(detectorScaleFactor)  \
  X(trackingRegionMargin)

// The result's `mode`: X(name), numbered 0, 1, ... (aumotion::TrackMode).
#define AU_MODES(X) X(none) X(detected) X(tracked)

// Decoded video frames the core converts itself (au_tracker_load_yuv; yuv_frame.hpp): VideoFrame.format
// and VideoColorSpace.matrix names -> codes.
#define AU_YUV_LAYOUTS(X) X(I420, 1) X(NV12, 2)
#define AU_YUV_MATRICES(X) X(bt601, 1) X(bt709, 2)

// Return codes of the int entry points: X(name, value). Negative = failure; the tracker's error
// text (au_tracker_error) then says why.
#define AU_ERRORS(X) X(ok, 0) X(args, -1) X(model, -2) X(notReady, -3) X(size, -4)

namespace aumotion::abi {

constexpr int kVersion = 1;
constexpr int kMaxFrameSide = 8192;  // 8K frames; anything larger is rejected, not allocated
// A face box the core fits from (au_tracker_fit_box, au_tracker_acquire) is at least this many pixels
// wide and high; a detector must drop smaller boxes before it hands them over (web/src/faceDetector.js
// and its Python twin read this value from au_abi_json, `minBoxSide`).
constexpr int kMinBoxSide = 4;

constexpr int sumBefore(const int* lengths, int i) {
  int offset = 0;
  for (int k = 0; k < i; ++k) offset += lengths[k];
  return offset;
}

// One layout from a field list: the enum of its fields, their lengths, offset(), length() and the
// total size. Written once so the result and the pose layouts cannot follow different rules.
#define AU_LAYOUT_NAME(name, length) name,
#define AU_LAYOUT_LENGTH(name, length) length,
#define AU_DEFINE_LAYOUT(Type, FIELDS, kSize)                                    \
  enum class Type : int { FIELDS(AU_LAYOUT_NAME) count };                        \
  constexpr int k##Type##Lengths[] = {FIELDS(AU_LAYOUT_LENGTH)};                 \
  constexpr int offset(Type f) { return sumBefore(k##Type##Lengths, int(f)); }  \
  constexpr int length(Type f) { return k##Type##Lengths[int(f)]; }             \
  constexpr int kSize = offset(Type::count);

AU_DEFINE_LAYOUT(Result, AU_RESULT_FIELDS, kResultSize)
AU_DEFINE_LAYOUT(Pose, AU_POSE_FIELDS, kPoseSize)
#undef AU_DEFINE_LAYOUT
#undef AU_LAYOUT_LENGTH
#undef AU_LAYOUT_NAME

enum class Option : int {
#define AU_X(name) name,
  AU_OPTIONS(AU_X)
#undef AU_X
  count
};

enum class Mode : int {
#define AU_X(name) name,
  AU_MODES(AU_X)
#undef AU_X
  count
};

enum class Status : int {
#define AU_X(name, value) name = value,
  AU_ERRORS(AU_X)
#undef AU_X
};

}  // namespace aumotion::abi
