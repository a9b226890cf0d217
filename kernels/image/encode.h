#pragma once
// Encoders and decoders: JPEG through TurboJPEG (the stream format), PNG through zlib
// (encoding) and OpenImageIO (decoding), EXR through OpenImageIO. Failures throw ImageError
// with the path or the library's message.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/image.h"

namespace hardline {

class ImageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class ImageFormat { Png, Jpeg, Exr };

// By extension: .png, .jpg/.jpeg, .exr (case-insensitive); throws ImageError otherwise.
ImageFormat image_format_from_path(const std::string& path);

// `strips`: horizontal strips encoded side by side and joined by restart markers (the
// same pixels when decoded); 0 picks one per core for frames of 256k pixels and more.
std::vector<uint8_t> encode_jpeg(const ImageRGB8& image, int quality = 90, int strips = 0);
ImageRGB8 decode_jpeg(const std::vector<uint8_t>& bytes);

// zlib's fastest level in `strips` horizontal strips deflated in parallel and joined into one
// stream (0: two per core); 8-bit RGB, decodable by any PNG reader.
std::vector<uint8_t> encode_png(const ImageRGB8& image, int strips = 0);
ImageRGB8 decode_png(const std::vector<uint8_t>& bytes);

// Writes display-referred 8-bit (PNG/JPEG) or scene-linear float (EXR) images.
void write_image(const std::string& path, const ImageRGB8& display);
void write_exr(const std::string& path, const ImageRGBf& linear);
ImageRGBf read_exr(const std::string& path);
ImageRGB8 read_image_rgb8(const std::string& path);  // PNG or JPEG file

void write_file(const std::string& path, const std::vector<uint8_t>& bytes);

}  // namespace hardline
