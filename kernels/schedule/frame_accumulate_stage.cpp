// Past one sample per pixel: a still view whose every pixel is traced (the full render) goes
// on to FrameRequest::still_spp samples per pixel, pass after pass of stratified positions
// in each pixel and further AO rays (render_accumulated's passes, summed in its order, so
// the converged view is its image bit for bit), as many tiles a frame as its deadline allows.
#include <algorithm>
#include <cstdint>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "schedule/frame_stages.h"
#include "trace/render_full.h"

namespace hardline {

bool FrameSession::accumulating(const FrameRequest& req, const TraceRun& run) const {
  return run.refined && !run.reactive && state_ && state_->full && req.still_spp > 1 &&
         req.view == FrameView::Color && (req.mode == SamplingMode::Adaptive || req.mode == SamplingMode::Pattern);
}

RenderedFrame FrameSession::accumulate_samples(const FrameRequest& req, const TraceContext& ctx, TraceRun& run,
                                               FrameStats& st) {
  Progressive& s = *state_;
  const size_t pixels = size_t(req.width) * size_t(req.height);
  if (s.sum.empty()) s.sum.assign(s.samples.values.rgb.begin(), s.samples.values.rgb.end());  // pass 0
  if (s.pass.width != req.width || s.pass.height != req.height) s.pass = ImageRGBf(req.width, req.height);
  const int tiles = full_frame_tiles(req.width, req.height);
  const int tiles_x = (req.width + kTileSize - 1) / kTileSize;
  TraceContext pass_ctx = ctx;
  run.t_trace = run.t_full = clock_();
  run.planned_stop = std::max(run.stop, run.t_trace);
  st.budget_ms = std::max(0.0, ns_to_ms(run.stop - run.t_trace));
  // Tiles until the stop, by the last parts' cost per tile (4 before one is known).
  while (s.spp < req.still_spp && clock_() < run.stop) {
    const double left = double(run.stop - clock_());
    const int n = full_ns_per_tile_ > 0.0 ? int(std::clamp(left / full_ns_per_tile_, 1.0, double(tiles))) : 4;
    const int first = s.next_tile, end = std::min(tiles, first + n);
    pass_ctx.sample_index = uint32_t(s.spp);
    const int64_t t0 = clock_();
    st.rays += render_full_tiles(pass_ctx, s.pass, first, end);
    full_ns_per_tile_ = running_mean(full_ns_per_tile_, double(clock_() - t0) / double(end - first));
    tbb::parallel_for(first, end, [&](int t) {  // the tiles' pixels into the sum (tiles share none)
      const int x0 = (t % tiles_x) * kTileSize, y0 = (t / tiles_x) * kTileSize;
      for (int y = y0; y < std::min(req.height, y0 + kTileSize); ++y)
        for (int x = x0; x < std::min(req.width, x0 + kTileSize); ++x)
          for (int c = 0; c < 3; ++c) {
            const size_t i = (size_t(y) * size_t(req.width) + size_t(x)) * 3 + size_t(c);
            s.sum[i] += double(s.pass.rgb[i]);
          }
    });
    s.next_tile = end;
    if (s.next_tile == tiles) {
      s.next_tile = 0;
      ++s.spp;
    }
  }
  run.stopped = clock_();
  st.trace_ms = ns_to_ms(run.stopped - run.t_trace);
  // The mean of each pixel's samples: one more in the tiles the current pass has reached.
  const int64_t post = clock_();
  ImageRGBf image(req.width, req.height);
  tbb::parallel_for(tbb::blocked_range<int>(0, req.height, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < req.width; ++x) {
        const size_t p = size_t(y) * size_t(req.width) + size_t(x);
        const int tile = (y / kTileSize) * tiles_x + x / kTileSize;
        const double n = double(s.spp + (tile < s.next_tile ? 1 : 0));
        for (int c = 0; c < 3; ++c) image.rgb[p * 3 + size_t(c)] = float(s.sum[p * 3 + size_t(c)] / n);
      }
  });
  st.reconstruct_ms = ns_to_ms(clock_() - post);
  st.pixels_traced = pixels;
  st.traced_fraction = 1.0;
  st.samples_per_pixel = s.spp;
  st.converged = s.spp >= req.still_spp;
  return finish(req, &image, st, run.due, post, run.planned_stop);
}

}  // namespace hardline
