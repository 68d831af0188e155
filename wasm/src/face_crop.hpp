// The aligned face crop the AU regressor sees: a similarity transform that maps rigid landmarks
// (eye corners, nose) onto a fixed template, so expressions (an open jaw, raised brows) move inside
// the crop instead of moving the crop. Training (native) and run time (WASM) call this same code.
#pragma once
#include <cstdint>
#include "geometry.hpp"
#include "image.hpp"
#include "sdm_model.hpp"

namespace aumotion {

constexpr int kCropMinSize = 16;
constexpr int kCropMaxSize = 512;

// Crop -> image similarity for `landmarks` and a square crop of `size` pixels.
Similarity faceCropTransform(const Shape68& landmarks, int size);

// The frame pixels cropFace reads for `landmarks` (the crop's corners in the frame, widened by the bilinear
// neighbour and a pixel of rounding; not clipped to the frame): the whole plane when a landmark is not finite.
PixelRect cropFootprint(const Shape68& landmarks, int size);

// Writes size*size*3 RGB bytes (bilinear, border clamped) from an RGBA (channels 4) or gray
// (channels 1) frame. Returns false on bad arguments.
bool cropFace(const uint8_t* pixels, int width, int height, int channels, const Shape68& landmarks, int size,
              uint8_t* outRgb);

}  // namespace aumotion
