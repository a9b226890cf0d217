// Image codecs: JPEG via TurboJPEG for the stream, PNG decoding and EXR via OpenImageIO
// (PNG encoding: png_encode.cpp).
// OpenImageIO's headers stay in this translation unit (they cost ~2 s each, TOOLCHAIN.md).
#include "image/encode.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <turbojpeg.h>

namespace hardline {

namespace {

// Every codec entry point checks the buffer first, so libraries never read out of bounds.
template <typename Image>
void check_image(const Image& image, const char* what) {
  if (image.width <= 0 || image.height <= 0)
    throw ImageError(std::string(what) + ": empty image (" + std::to_string(image.width) + "x" +
                     std::to_string(image.height) + ")");
  const size_t expected = size_t(image.width) * size_t(image.height) * 3;
  if (image.rgb.size() != expected)
    throw ImageError(std::string(what) + ": buffer holds " + std::to_string(image.rgb.size()) +
                     " values, but " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                     " RGB needs " + std::to_string(expected));
}

std::string lower_extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

// OIIO keeps errors per object and globally; take whichever has text.
template <typename Obj>
std::string oiio_error(const Obj* obj) {
  std::string msg = obj ? obj->geterror() : std::string();
  if (msg.empty()) msg = OIIO::geterror();
  return msg.empty() ? std::string("unknown OpenImageIO error") : msg;
}

// Turns an interleaved 8-bit buffer into RGB: grey (+alpha) is replicated, alpha and extras dropped.
ImageRGB8 to_rgb8(const std::vector<uint8_t>& src, int width, int height, int channels) {
  ImageRGB8 out(width, height);
  const size_t n = size_t(width) * size_t(height);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* s = &src[i * size_t(channels)];
    uint8_t* d = &out.rgb[i * 3];
    if (channels >= 3) {
      d[0] = s[0], d[1] = s[1], d[2] = s[2];
    } else {
      d[0] = d[1] = d[2] = s[0];
    }
  }
  return out;
}

// Reads subimage 0 of an opened input as 8-bit RGB; `where` names the file or "PNG data".
ImageRGB8 read_rgb8(OIIO::ImageInput& in, const std::string& where) {
  const OIIO::ImageSpec& spec = in.spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw ImageError(where + ": image has no pixels (" + std::to_string(spec.width) + "x" +
                     std::to_string(spec.height) + "x" + std::to_string(spec.nchannels) + ")");
  std::vector<uint8_t> pixels(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
  if (!in.read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, pixels.data()))
    throw ImageError(where + ": cannot decode: " + oiio_error(&in));
  return to_rgb8(pixels, spec.width, spec.height, spec.nchannels);
}

struct TjHandle {
  tjhandle h;
  explicit TjHandle(tjhandle handle) : h(handle) {
    if (!h) throw ImageError(std::string("TurboJPEG: cannot create a handle: ") + tjGetErrorStr2(nullptr));
  }
  ~TjHandle() { tjDestroy(h); }
  TjHandle(const TjHandle&) = delete;
  TjHandle& operator=(const TjHandle&) = delete;
};

}  // namespace

ImageFormat image_format_from_path(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".png") return ImageFormat::Png;
  if (ext == ".jpg" || ext == ".jpeg") return ImageFormat::Jpeg;
  if (ext == ".exr") return ImageFormat::Exr;
  throw ImageError("'" + path + "': unknown image extension '" + ext +
                   "'; supported: .png, .jpg, .jpeg, .exr (any case)");
}

namespace {

// One baseline JPEG of `height` rows from `rgb` (rows of width * 3 bytes).
std::vector<uint8_t> compress_jpeg(const uint8_t* rgb, int width, int height, int subsamp, int quality, int flags) {
  TjHandle tj(tjInitCompress());
  unsigned char* jpeg = nullptr;
  unsigned long size = 0;
  if (tjCompress2(tj.h, rgb, width, width * 3, height, TJPF_RGB, &jpeg, &size, subsamp, quality, flags) != 0) {
    std::string msg = tjGetErrorStr2(tj.h);
    tjFree(jpeg);
    throw ImageError("encode_jpeg: TurboJPEG: " + msg);
  }
  std::vector<uint8_t> out(jpeg, jpeg + size);
  tjFree(jpeg);
  return out;
}

// Where a TurboJPEG stream's frame header (SOF) and scan header (SOS) lie.
struct JpegLayout {
  size_t sof = 0;                    // the SOF marker's offset
  size_t sos = 0, scan_data = 0;     // the SOS marker's offset, and the entropy-coded data's
};

JpegLayout jpeg_layout(const std::vector<uint8_t>& j) {
  JpegLayout at;
  size_t i = 2;  // after SOI
  while (i + 4 <= j.size() && j[i] == 0xFF) {
    const uint8_t marker = j[i + 1];
    const size_t length = size_t(j[i + 2]) << 8 | j[i + 3];
    if (marker == 0xC0 || marker == 0xC1) at.sof = i;
    if (marker == 0xDA) {
      at.sos = i;
      at.scan_data = i + 2 + length;
      break;
    }
    i += 2 + length;
  }
  if (at.sof == 0 || at.scan_data == 0 || at.scan_data + 2 > j.size() || j[j.size() - 2] != 0xFF || j.back() != 0xD9)
    throw ImageError("encode_jpeg: unexpected stream layout from TurboJPEG");
  return at;
}

// Large frames are encoded in horizontal strips side by side and joined with restart
// markers: a restart resets the DC predictors, which is exactly how each strip's own
// stream begins, so the joined stream decodes to the pixels of a one-piece encoding
// (same tables, same blocks) at about 1 / strips of its time. 1024x768 at 4:2:0: 1.6 ms
// in one piece on this 2-core machine.
constexpr size_t kStripMinPixels = size_t(1) << 18;

std::vector<uint8_t> encode_jpeg_strips(const ImageRGB8& image, int subsamp, int quality, int flags, int strips) {
  const int mcu = subsamp == TJSAMP_420 ? 16 : 8;  // MCU height (and width) in pixels
  const int mcu_rows = (image.height + mcu - 1) / mcu, mcus_per_row = (image.width + mcu - 1) / mcu;
  // A restart interval counts MCUs in 16 bits.
  const int rows_per_strip = std::min((mcu_rows + strips - 1) / strips, 65535 / mcus_per_row);
  strips = (mcu_rows + rows_per_strip - 1) / rows_per_strip;
  std::vector<std::vector<uint8_t>> part(static_cast<size_t>(strips));
  tbb::parallel_for(0, strips, [&](int k) {
    const int y0 = k * rows_per_strip * mcu, y1 = std::min(image.height, y0 + rows_per_strip * mcu);
    part[size_t(k)] = compress_jpeg(image.rgb.data() + size_t(y0) * size_t(image.width) * 3, image.width, y1 - y0,
                                    subsamp, quality, flags);
  });
  const std::vector<uint8_t>& first = part[0];
  const JpegLayout head = jpeg_layout(first);
  std::vector<uint8_t> out(first.begin(), first.begin() + std::ptrdiff_t(head.sos));
  out[head.sof + 5] = uint8_t(image.height >> 8);  // the frame header states the whole height
  out[head.sof + 6] = uint8_t(image.height & 0xFF);
  const int interval = rows_per_strip * mcus_per_row;
  const uint8_t dri[] = {0xFF, 0xDD, 0x00, 0x04, uint8_t(interval >> 8), uint8_t(interval & 0xFF)};
  out.insert(out.end(), std::begin(dri), std::end(dri));
  out.insert(out.end(), first.begin() + std::ptrdiff_t(head.sos), first.begin() + std::ptrdiff_t(head.scan_data));
  for (int k = 0; k < strips; ++k) {
    const std::vector<uint8_t>& j = part[size_t(k)];
    const JpegLayout at = k == 0 ? head : jpeg_layout(j);
    if (k > 0) {  // RST0..RST7, cycling
      out.push_back(0xFF);
      out.push_back(uint8_t(0xD0 + ((k - 1) & 7)));
    }
    out.insert(out.end(), j.begin() + std::ptrdiff_t(at.scan_data), j.end() - 2);
  }
  out.push_back(0xFF);
  out.push_back(0xD9);
  return out;
}

}  // namespace

std::vector<uint8_t> encode_jpeg(const ImageRGB8& image, int quality, int strips) {
  check_image(image, "encode_jpeg");
  if (quality < 1 || quality > 100)
    throw ImageError("encode_jpeg: quality " + std::to_string(quality) + " is outside 1..100");
  if (strips < 0) throw ImageError("encode_jpeg: strips must be 0 (automatic) or more, got " + std::to_string(strips));
  // Below 90 is the stream profile: 4:2:0 halves the data and the fast DCT saves ~15% of
  // encode time (1024x768 q85: 1.5 vs 1.8 ms). From 90 up the caller asked for fidelity:
  // 4:4:4 keeps thin coloured edges that 4:2:0 would smear, and the accurate DCT.
  const bool stream = quality < 90;
  const int subsamp = stream ? TJSAMP_420 : TJSAMP_444;
  const int flags = stream ? TJFLAG_FASTDCT : TJFLAG_ACCURATEDCT;
  if (strips == 0) strips = size_t(image.width) * size_t(image.height) >= kStripMinPixels
                                ? tbb::this_task_arena::max_concurrency() : 1;
  if (strips > 1) return encode_jpeg_strips(image, subsamp, quality, flags, strips);
  return compress_jpeg(image.rgb.data(), image.width, image.height, subsamp, quality, flags);
}

ImageRGB8 decode_jpeg(const std::vector<uint8_t>& bytes) {
  if (bytes.empty()) throw ImageError("decode_jpeg: no data");
  TjHandle tj(tjInitDecompress());
  int width = 0, height = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(tj.h, bytes.data(), bytes.size(), &width, &height, &subsamp, &colorspace) != 0)
    throw ImageError(std::string("decode_jpeg: not a JPEG stream: ") + tjGetErrorStr2(tj.h));
  if (width <= 0 || height <= 0)
    throw ImageError("decode_jpeg: stream declares an empty image");
  ImageRGB8 out(width, height);
  // Warnings (e.g. trailing junk) still yield a full image, so only fatal errors throw.
  if (tjDecompress2(tj.h, bytes.data(), bytes.size(), out.rgb.data(), width, width * 3, height, TJPF_RGB,
                    TJFLAG_ACCURATEDCT) != 0 &&
      tjGetErrorCode(tj.h) == TJERR_FATAL)
    throw ImageError(std::string("decode_jpeg: TurboJPEG: ") + tjGetErrorStr2(tj.h));
  return out;
}

ImageRGB8 decode_png(const std::vector<uint8_t>& bytes) {
  if (bytes.empty()) throw ImageError("decode_png: no data");
  OIIO::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  auto in = OIIO::ImageInput::create("png");
  if (!in) throw ImageError("decode_png: no PNG reader: " + OIIO::geterror());
  // create() with do_open=false drops the proxy in 2.4, so hand it over explicitly.
  if (!in->set_ioproxy(&proxy)) throw ImageError("decode_png: PNG reader takes no IOProxy: " + oiio_error(in.get()));
  OIIO::ImageSpec spec;
  if (!in->open("mem.png", spec)) throw ImageError("decode_png: not a PNG stream: " + oiio_error(in.get()));
  ImageRGB8 image = read_rgb8(*in, "decode_png");
  in->close();
  return image;
}

void write_image(const std::string& path, const ImageRGB8& display) {
  switch (image_format_from_path(path)) {
    case ImageFormat::Png:
      write_file(path, encode_png(display));
      return;
    case ImageFormat::Jpeg:
      write_file(path, encode_jpeg(display, 95));  // stills: quality over size
      return;
    case ImageFormat::Exr:
      throw ImageError("'" + path + "': EXR holds scene-linear floats; use write_exr with the linear image, "
                       "or save the 8-bit display image as .png or .jpg");
  }
}

void write_exr(const std::string& path, const ImageRGBf& linear) {
  check_image(linear, ("write_exr '" + path + "'").c_str());
  if (image_format_from_path(path) != ImageFormat::Exr)
    throw ImageError("write_exr: '" + path + "' does not end in .exr");
  auto out = OIIO::ImageOutput::create(path);
  if (!out) throw ImageError("write_exr '" + path + "': no EXR writer: " + OIIO::geterror());
  // FLOAT rather than HALF: the file round-trips the renderer's values exactly.
  OIIO::ImageSpec spec(linear.width, linear.height, 3, OIIO::TypeDesc::FLOAT);
  spec.attribute("compression", "zip");
  spec.attribute("oiio:ColorSpace", "Linear");
  if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, linear.rgb.data()) || !out->close())
    throw ImageError("write_exr '" + path + "': " + oiio_error(out.get()));
}

ImageRGBf read_exr(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw ImageError("read_exr '" + path + "': cannot open: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw ImageError("read_exr '" + path + "': image has no pixels");
  std::vector<float> pixels(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()))
    throw ImageError("read_exr '" + path + "': cannot decode: " + oiio_error(in.get()));
  ImageRGBf out(spec.width, spec.height);
  const size_t n = size_t(spec.width) * size_t(spec.height);
  const size_t ch = size_t(spec.nchannels);
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < 3; ++c) out.rgb[i * 3 + c] = pixels[i * ch + (ch >= 3 ? c : 0)];
  }
  return out;
}

ImageRGB8 read_image_rgb8(const std::string& path) {
  const std::string where = "'" + path + "'";
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw ImageError(where + ": cannot open image: " + OIIO::geterror());
  ImageRGB8 image = read_rgb8(*in, where);
  in->close();
  return image;
}

void write_file(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "wb"), &std::fclose);
  if (!f) throw ImageError("cannot open '" + path + "' for writing: " + std::strerror(errno));
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f.get()) != bytes.size())
    throw ImageError("cannot write '" + path + "': " + std::strerror(errno));
  // fclose flushes; a full disk shows up here, not in fwrite.
  if (std::fclose(f.release()) != 0) throw ImageError("cannot write '" + path + "': " + std::strerror(errno));
}

}  // namespace hardline
