// PNG for frames under a deadline: zlib's fastest level over the "Up" filter, horizontal
// strips deflated side by side and joined at byte-aligned flush points (as pigz joins its
// blocks), so the stream is one ordinary zlib stream any decoder reads. OpenImageIO's
// writer (libpng at level 6, adaptive filters) took longer than the deadlines stills are
// asked for (docs/results/2026-12-22-stills.md).
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <zlib.h>

#include "image/encode.h"

namespace hardline {

namespace {

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  out.push_back(uint8_t(v >> 24));
  out.push_back(uint8_t(v >> 16));
  out.push_back(uint8_t(v >> 8));
  out.push_back(uint8_t(v));
}

// A chunk: length, type, data, and the CRC of type and data.
void put_chunk(std::vector<uint8_t>& out, const char type[4], const uint8_t* data, size_t size) {
  put_u32(out, uint32_t(size));
  const size_t at = out.size();
  out.insert(out.end(), type, type + 4);
  if (size) out.insert(out.end(), data, data + size);
  put_u32(out, uint32_t(crc32_z(crc32(0, nullptr, 0), out.data() + at, size + 4)));
}

// Rows [y0, y1) with the Up filter (the first row of the image with None): each byte minus
// the one above it. Flat and vertically smooth areas, most of a rendered frame, become runs
// of zeros that deflate's fastest level codes in few bits.
std::vector<uint8_t> filter_rows(const ImageRGB8& image, int y0, int y1) {
  const size_t stride = size_t(image.width) * 3;
  std::vector<uint8_t> rows(size_t(y1 - y0) * (stride + 1));
  uint8_t* dst = rows.data();
  for (int y = y0; y < y1; ++y) {
    const uint8_t* cur = image.rgb.data() + size_t(y) * stride;
    if (y == 0) {
      *dst++ = 0;
      std::memcpy(dst, cur, stride);
    } else {
      *dst++ = 2;
      const uint8_t* up = cur - stride;
      for (size_t i = 0; i < stride; ++i) dst[i] = uint8_t(cur[i] - up[i]);
    }
    dst += stride;
  }
  return rows;
}

struct Strip {
  std::vector<uint8_t> deflated;  // raw deflate, ending at a byte-aligned flush (or the end)
  uLong adler = 1;
  size_t size = 0;  // filtered bytes in
};

Strip deflate_strip(const ImageRGB8& image, int y0, int y1, bool last) {
  const std::vector<uint8_t> rows = filter_rows(image, y0, y1);
  Strip s;
  s.size = rows.size();
  s.adler = adler32_z(adler32(0, nullptr, 0), rows.data(), rows.size());
  z_stream z{};
  // Raw deflate (negative window bits): the zlib header and checksum are written once for
  // the joined stream. Z_RLE finds the filter's runs of zeros at a fraction of the default
  // strategy's time.
  if (deflateInit2(&z, 1, Z_DEFLATED, -15, 8, Z_RLE) != Z_OK) throw ImageError("encode_png: zlib deflateInit2 failed");
  s.deflated.resize(deflateBound(&z, uLong(rows.size())) + 16);
  z.next_in = const_cast<Bytef*>(rows.data());
  z.avail_in = uInt(rows.size());
  z.next_out = s.deflated.data();
  z.avail_out = uInt(s.deflated.size());
  // A full flush leaves the strip's output byte-aligned and self-contained, so the next
  // strip's blocks can follow it directly; only the last strip finishes the stream.
  const int rc = deflate(&z, last ? Z_FINISH : Z_FULL_FLUSH);
  const bool ok = last ? rc == Z_STREAM_END : rc == Z_OK && z.avail_in == 0;
  s.deflated.resize(s.deflated.size() - z.avail_out);
  deflateEnd(&z);
  if (!ok) throw ImageError("encode_png: zlib deflate failed");
  return s;
}

// Strips of at least this many rows: fewer, and the flush points cost more than they save.
constexpr int kMinStripRows = 32;

}  // namespace

std::vector<uint8_t> encode_png(const ImageRGB8& image, int strips) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != size_t(image.width) * size_t(image.height) * 3)
    throw ImageError("encode_png: the image buffer does not match its " + std::to_string(image.width) + "x" +
                     std::to_string(image.height) + " RGB size");
  if (image.width > (1 << 24) || image.height > (1 << 24))
    throw ImageError("encode_png: images up to 16777216 pixels a side");
  if (strips < 0) throw ImageError("encode_png: strips must be 0 (automatic) or more, got " + std::to_string(strips));
  if (strips == 0) strips = tbb::this_task_arena::max_concurrency() * 2;
  strips = std::clamp(strips, 1, std::max(1, image.height / kMinStripRows));
  const int rows_per_strip = (image.height + strips - 1) / strips;
  strips = (image.height + rows_per_strip - 1) / rows_per_strip;

  std::vector<Strip> part(static_cast<size_t>(strips));
  tbb::parallel_for(0, strips, [&](int k) {
    const int y0 = k * rows_per_strip, y1 = std::min(image.height, y0 + rows_per_strip);
    part[size_t(k)] = deflate_strip(image, y0, y1, k == strips - 1);
  });

  size_t deflated = 0;
  for (const Strip& s : part) deflated += s.deflated.size();
  std::vector<uint8_t> idat;
  idat.reserve(deflated + 6);
  idat.push_back(0x78);  // zlib header: deflate, 32 KB window, fastest level; FCHECK makes it a multiple of 31
  idat.push_back(0x01);
  uLong adler = part[0].adler;
  for (size_t k = 0; k < part.size(); ++k) {
    idat.insert(idat.end(), part[k].deflated.begin(), part[k].deflated.end());
    if (k > 0) adler = adler32_combine(adler, part[k].adler, z_off_t(part[k].size));
  }
  put_u32(idat, uint32_t(adler));

  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  out.reserve(idat.size() + 64);
  std::vector<uint8_t> ihdr;
  put_u32(ihdr, uint32_t(image.width));
  put_u32(ihdr, uint32_t(image.height));
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, adaptive filters, no interlace
  put_chunk(out, "IHDR", ihdr.data(), ihdr.size());
  constexpr size_t kChunkMax = size_t(1) << 30;  // a chunk's length is 31 bits
  for (size_t at = 0; at < idat.size(); at += kChunkMax)
    put_chunk(out, "IDAT", idat.data() + at, std::min(kChunkMax, idat.size() - at));
  put_chunk(out, "IEND", nullptr, 0);
  return out;
}

}  // namespace hardline
