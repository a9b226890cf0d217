// The paper's baseline (§6): regular subsampling, the largest frame of the same aspect whose
// full-quality trace fits the budget, upscaled bilinearly.
#include <algorithm>
#include <cstdint>

#include "reconstruct/subsample.h"
#include "schedule/frame_stages.h"
#include "trace/render_full.h"

namespace hardline {

RenderedFrame FrameSession::render_subsampled(const FrameRequest& req) {
  const PostTraceReserve& reserve = reserve_of(req);
  const int64_t due = req.arrival_ns + ms_to_ns(req.deadline_ms);
  const double frame_pixels = double(req.width) * double(req.height);
  FrameStats st;
  st.deadline_ms = req.deadline_ms;
  state_.reset();
  const int64_t t_start = clock_();
  if (subsample_ns_per_pixel_ <= 0.0) {  // probe at 1/8 resolution once
    const int pw = std::max(1, req.width / 8), ph = std::max(1, req.height / 8);
    ImageRGBf probe;
    const int64_t t0 = clock_();
    render_full(TraceContext(*scene_, req.camera, shading_, pw, ph), probe);
    subsample_ns_per_pixel_ = double(clock_() - t0) / (double(pw) * double(ph));
  }
  const double budget_ns = double(due - clock_() - reserve.reserve_ns());
  // The largest frame of the same aspect whose trace fits the budget.
  // The dearest pixel of the last few frames, and 20 % more: the trace cannot stop early,
  // and from one view to the next of an orbit its cost per pixel moves by up to 20 % (the
  // mean of the last two let the baseline run 10-20 % past its budget at 10 fps).
  double per_pixel = subsample_ns_per_pixel_;
  for (const double v : subsample_recent_) per_pixel = std::max(per_pixel, v);
  per_pixel *= 1.2;
  const double fraction = std::clamp(budget_ns / (per_pixel * frame_pixels), 1e-4, 1.0);
  const SubsampleSize low = subsample_size(req.width, req.height, fraction);
  const int lw = low.width, lh = low.height;
  ImageRGBf small;
  const int64_t t0 = clock_();
  st.rays = render_full(TraceContext(*scene_, req.camera, shading_, lw, lh), small);
  const int64_t traced = clock_() - t0;
  subsample_ns_per_pixel_ = double(traced) / (double(lw) * double(lh));
  subsample_recent_[subsample_next_++ % subsample_recent_.size()] = subsample_ns_per_pixel_;
  st.trace_ms = ns_to_ms(traced);
  st.budget_ms = budget_ns / 1e6;
  st.subsample_scale = double(lw) / double(req.width);
  st.pixels_traced = st.rays_this_frame = size_t(lw) * size_t(lh);
  st.traced_fraction = double(st.pixels_traced) / frame_pixels;
  st.plan_ms = ns_to_ms(t0 - t_start);
  const int64_t post = clock_();
  ImageRGB8 shown(req.width, req.height);  // the display transform row by row, as adaptive frames do
  upscale_bilinear_rows(small, req.width, req.height, display_rows_into(shown));
  st.reconstruct_ms = ns_to_ms(clock_() - post);
  return finish(req, nullptr, st, due, post, post, &shown);
}

}  // namespace hardline
