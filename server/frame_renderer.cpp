// The service's frame renderer: protocol settings -> a FrameSession request, run through
// the shared EDF scheduler, admitted by capacity (kernels/schedule).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>

#include "features/volume_isosurface.h"
#include "frame_renderer.h"
#include "schedule/frame_scheduler.h"
#include "schedule/frame_session.h"
#include "schedule/still_queue.h"
#include "still_session_pool.h"
#include "trace/shading.h"
#include "trace/transfer_function.h"
#include "trace/volume_render.h"

namespace hardline {

namespace {

// Per viewer: its FrameSession (progressive state, reserve) and its admitted share.
struct DeadlineSessionState final : SessionState {
  std::unique_ptr<FrameSession> session;
  std::shared_ptr<const ResidentScene> scene;  // what `session` was made for
  std::shared_ptr<const FeatureCache> features;  // what `session` was made with
  ShadingSettings shading;
  // Volume scenes: the session's transfer function, and its feature lines when they differ
  // from the scene's default (ct-bone) ones, rebuilt in the background on every change.
  std::optional<protocol::TransferFunctionSpec> tf_spec;
  double volume_step = 1.0;
  std::shared_ptr<const VolumeStyle> volume_style;
  std::unique_ptr<VolumeFeatureUpdater> volume_features;
  AdmissionControl* admission = nullptr;
  uint64_t id = 0;
  bool still = false;         // renders stills (render_still), not a viewer's stream
  int width = 0, height = 0;  // of the session's frames (a still session's pool size)
  size_t pixels() const { return size_t(width) * size_t(height); }
  ~DeadlineSessionState() override {
    if (admission) admission->release(id);
  }
};

bool same_shading(const ShadingSettings& a, const ShadingSettings& b) {
  return a.preset == b.preset && a.ao_samples == b.ao_samples && a.bounces == b.bounces && a.volume == b.volume;
}

TransferFunction to_transfer_function(const protocol::TransferFunctionSpec& spec) {
  if (spec.preset) return transfer_function_preset(*spec.preset);
  std::vector<TfPoint> points;
  for (const auto& p : spec.points)
    points.push_back(TfPoint{float(p[0]), glm::vec3(float(p[1]), float(p[2]), float(p[3])), float(p[4])});
  return TransferFunction(std::move(points), spec.name);
}

bool is_default_tf(const std::optional<protocol::TransferFunctionSpec>& spec) {
  return !spec || (spec->preset && *spec->preset == kDefaultTransferFunction);
}

class DeadlineFrameRenderer final : public FrameRenderer {
 public:
  explicit DeadlineFrameRenderer(const RendererOptions& o)
      : sample_reuse_(o.sample_reuse),
        still_pool_(kStillSessionsPerLook, o.still_memory_bytes / kStillSessionBytesPerPixel) {
    CostModel m = admission_.model();
    m.utilization = o.max_load;
    admission_.set_model(m);
  }
  std::unique_ptr<SessionState> new_session_state() override {
    auto s = std::make_unique<DeadlineSessionState>();
    s->id = next_id_++;
    return s;
  }

  std::optional<std::string> admit(SessionState& base, const ResidentScene& scene, int width, int height, double fps,
                                   double deadline_ms, const protocol::RenderSettings& settings) override {
    auto& state = static_cast<DeadlineSessionState&>(base);
    SessionDemand d;
    d.width = width;
    d.height = height;
    d.fps = fps;
    d.deadline_ms = deadline_ms;
    d.full_frames = settings.mode.value_or("") == "full";
    d.pixel_cost = pixel_cost(settings, scene);
    {  // a scene's lines and feature buffer cost what they cost: the bunny's twice the default's
      std::lock_guard<std::mutex> lock(learn_mutex_);
      if (auto it = scene_cost_.find(scene.name); it != scene_cost_.end()) {
        d.fixed_ns_per_pixel = it->second.fixed.ns_per_pixel(width, height, deadline_ms);
        d.coarsest_fixed_ns_per_pixel = it->second.coarsest_fixed_ns_per_pixel;
        d.coarse_ns_per_ray = it->second.coarse_ns_per_ray;
      }
    }
    const AdmissionDecision decision = admission_.admit(state.id, d);
    if (!decision.admitted) return decision.reason;
    state.admission = &admission_;
    return std::nullopt;
  }

  // A traced pixel of `settings`' look against the fast look the cost model is measured in
  // (primary + shadow): its rays. A volume's DVR ray costs what it costs whatever the look.
  static double pixel_cost(const protocol::RenderSettings& settings, const ResidentScene& scene) {
    if (scene.scene->data().volume) return 1.0;
    return covered_pixel_rays(requested_look(settings)) / covered_pixel_rays(shading_preset(ShadingPreset::Fast));
  }

  // The look a session's settings ask for (the fast look unless they name one), before a
  // volume's style is set.
  static ShadingSettings requested_look(const protocol::RenderSettings& s) {
    ShadingSettings look = shading_preset(parse_shading_preset(s.shading.value_or("fast")));
    if (s.ao_samples) look.ao_samples = *s.ao_samples;
    return look;
  }

  std::string calibrate(const ResidentScene& scene, int width, int height) override {
    const CostModel measured =
        measure_cost_model(scene.scene, scene.features, shading_preset(ShadingPreset::Fast), width, height,
                           scene.features ? SamplingMode::Adaptive : SamplingMode::Pattern);
    // The numbers admission will reckon with, so an operator can tell a noisy start-up
    // measurement (a refusal reason quotes shares computed from these) from a slow machine.
    std::string plans;
    for (const auto& [scale, ns] : measured.fixed.plan_ns_per_pixel) {
      char one[48];
      std::snprintf(one, sizeof one, "%s%.1f at 1/%d", plans.empty() ? "" : ", ", ns, scale);
      plans += one;
    }
    char line[384];
    std::snprintf(line, sizeof line,
                  "at %dx%d: plan %s ns/pixel, then %.1f ns/pixel, %.0f ns/ray; least frame %.1f ns/pixel + %.0f "
                  "ns/ray",
                  width, height, plans.c_str(), measured.fixed.post_ns_per_pixel, measured.ns_per_ray,
                  measured.coarsest_fixed_ns_per_pixel, measured.coarse_ns_per_ray);
    std::lock_guard<std::mutex> lock(learn_mutex_);
    scene_cost_[scene.name] = {measured.fixed, measured.coarsest_fixed_ns_per_pixel, measured.coarse_ns_per_ray};
    if (frames_learnt_ > 0) return line;  // real frames already taught the model
    CostModel m = admission_.model();
    m.fixed = measured.fixed;  // what frame_ns() reckons with from now on
    m.coarsest_fixed_ns_per_pixel = measured.coarsest_fixed_ns_per_pixel;
    m.ns_per_ray = measured.ns_per_ray;
    m.coarse_ns_per_ray = measured.coarse_ns_per_ray;
    admission_.set_model(m);
    frames_learnt_ = 1;  // later frames blend into this
    return line;
  }

  void prepare(const ServiceRequest& req, SessionState& base) override {
    auto& state = static_cast<DeadlineSessionState&>(base);
    ensure_session(req, state);
    // Two light frames off the clock: page faults, allocations and cold caches of the
    // planning stages land here instead of in the viewer's first deadline, and the second
    // (a refinement of the first) gives the reserve a warm measurement of the later stages.
    // At the session's deadline, so that they plan at the scale its frames will (a 1 s
    // deadline plans at the finest: 9 ms of a 640x480 bunny that no other frame could cut).
    ServiceRequest warm = req;
    if (!(warm.deadline_ms > 0.0)) warm.deadline_ms = 1000.0;
    warm.arrival_ns = 0;
    warm.settings.ray_fraction = 0.01;
    for (int i = 0; i < 2; ++i) render_frame(warm, state, false);
  }

  ServiceFrame render(const ServiceRequest& req, SessionState& base) override {
    return render_frame(req, static_cast<DeadlineSessionState&>(base), true);
  }

  ServiceFrame render_still(const ServiceRequest& req) override {
    const std::string key = look_key(req) + size_key(req.width, req.height) + deadline_class(req.deadline_ms);
    // Back to the pool however the still ends (a refused deadline included): a warm
    // session is what the next still of the look is planned with.
    struct Lease {
      DeadlineFrameRenderer& owner;
      const std::string& key;
      std::unique_ptr<DeadlineSessionState> state;
      ~Lease() { owner.give_back_still_session(key, std::move(state)); }
    } lease{*this, key, take_still_session(key)};
    ensure_session(req, *lease.state);
    FrameSession& session = *lease.state->session;
    session.forget_view();  // a still is its own view, never a refinement of the last
    if (!(req.deadline_ms > 0.0) || req.mode == FrameMode::Full) return render_frame(req, *lease.state, true);
    const ImageFormat format = format_of(req);
    const FrameSession::LeastFrame least = session.least_frame(format);
    refuse_unmeetable(req, format, least, session);
    // The frame ends early enough for its answer to reach the client by the deadline.
    ServiceRequest timed = req;
    timed.deadline_ms = std::max(0.1, req.deadline_ms - req.delivery_ms);
    // What the still holds the machine for, as the stills after it see it: the plan its
    // deadline affords (a plan is not cut short for a frame that comes after it), its least
    // lattice and its whole post-trace reserve (the median would let in stills whose tails
    // make the ones behind them late).
    const double hold_ns =
        least.total_ns() > 0.0
            ? session.plan_ns_for(req.deadline_ms) + least.lattice_ns + double(session.reserve_ns(format))
            : 0.0;
    const Waiting waiting(stills_waiting_, timed.arrival_ns + ms_to_ns(timed.deadline_ms), least.total_ns(), hold_ns);
    return render_frame(timed, *lease.state, true);
  }

  std::string warm_stills(std::shared_ptr<const ResidentScene> scene, int width, int height) override {
    std::string line = "at " + std::to_string(width) + "x" + std::to_string(height) + ", least frame as JPEG / PNG:";
    for (const double deadline_ms : kWarmStillDeadlinesMs) {
      const auto [jpeg_ms, png_ms] = warm_still_session(scene, width, height, deadline_ms);
      char part[96];
      std::snprintf(part, sizeof part, " %.1f / %.1f ms (for %.1f ms)", jpeg_ms, png_ms, deadline_ms);
      line += part;
    }
    return line;
  }

 private:
  // `learn_costs`: a served frame, which feeds the admission cost model (not a warm-up frame,
  // which is cold and off the record).
  ServiceFrame render_frame(const ServiceRequest& req, DeadlineSessionState& state, bool learn_costs) {
    const protocol::RenderSettings& s = req.settings;
    ensure_session(req, state);
    const bool features = state.features != nullptr;
    FrameRequest fr;
    fr.camera = req.camera;
    fr.width = req.width;
    fr.height = req.height;
    fr.settings = adaptive_settings(s, req.scene->scene->data().volume != nullptr);
    fr.mode = parse_sampling_mode(s.mode.value_or("adaptive"));
    if (fr.mode == SamplingMode::Adaptive && !features) fr.mode = SamplingMode::Pattern;  // lines still building
    if (req.mode == FrameMode::Full) fr.mode = SamplingMode::Full;
    // A still camera's refinement passes keep the session's deadline: each continues the queue.
    fr.deadline_ms = req.deadline_ms > 0.0 ? req.deadline_ms : 1000.0;
    fr.encoding = s.encoding.value_or(protocol::Encoding::Jpeg) == protocol::Encoding::Png ? ImageFormat::Png
                                                                                          : ImageFormat::Jpeg;
    fr.jpeg_quality = s.jpeg_quality.value_or(85);
    const std::string view = s.view.value_or("color");
    fr.view = view == "mask" ? FrameView::Mask : view == "featurebuf" ? FrameView::FeatureBuffer : FrameView::Color;
    if (s.ray_fraction) fr.max_rays = size_t(std::ceil(*s.ray_fraction * double(req.width) * double(req.height)));
    // A viewer's still camera goes on past the full render to a clean, antialiased image; a
    // still (POST /api/render) is one frame.
    fr.still_spp = state.still ? 1 : s.spp.value_or(kViewerStillSpp);
    fr.arrival_ns = req.arrival_ns > 0 ? req.arrival_ns : steady_now_ns();
    // A full frame goes in parts, so the sessions' frames due sooner run between them.
    const RenderedFrame f = fr.mode == SamplingMode::Full ? scheduler_.render_full_frame(*state.session, fr)
                                                          : scheduler_.submit_frame(*state.session, fr).get();
    // Full frames plan nothing and trace in their own look: the model learns from the others,
    // each frame's rays counted in the fast look's units (pixel_cost), as admission reckons.
    if (learn_costs && fr.mode != SamplingMode::Full && req.scene)
      learn(f.stats, req.scene->name, req.width, req.height, pixel_cost(req.settings, *req.scene));
    remember_costs(req, *state.session);
    if (f.stats.missed && learn_costs) {  // an operator's first question about a late frame: which stage took the time
      const FrameStats& st = f.stats;
      std::fprintf(stderr,
                   "late frame: session %llu, %.2f ms for a %.2f ms deadline (plan %.2f = depth %.2f + lines %.2f + "
                   "visibility %.2f + feature buffer %.2f at 1/%d + queue %.2f + samples %.2f; trace budget %.2f, "
                   "trace %.2f, reconstruct %.2f, display %.2f, encode %.2f)\n",
                   (unsigned long long)state.id, st.frame_ms, st.deadline_ms, st.plan_ms, st.depth_ms, st.lines_ms,
                   st.visibility_ms, st.featurebuf_ms, st.featurebuf_scale, st.queue_ms, st.samples_ms, st.budget_ms,
                   st.trace_ms, st.reconstruct_ms, st.display_ms, st.encode_ms);
    }

    ServiceFrame out;
    out.bytes = f.bytes;
    out.encoding = fr.encoding == ImageFormat::Png ? protocol::Encoding::Png : protocol::Encoding::Jpeg;
    out.width = req.width;
    out.height = req.height;
    out.stats.frame_ms = f.stats.frame_ms;
    out.stats.trace_ms = f.stats.trace_ms;
    out.stats.display_encode_ms = f.stats.display_ms + f.stats.encode_ms;
    out.stats.traced_share = f.stats.traced_fraction;
    out.stats.rays = f.stats.rays.total();
    out.stats.mode = to_string(fr.mode);
    out.stats.converged = f.stats.converged;
    return out;
  }

  // A volume scene's style and lines for the session's transfer function: the style is made
  // again only when the function or step changes (it caches the volume's occupancy), and
  // non-default lines come from a background rebuild, the previous lines serving meanwhile.
  static void update_volume(const ServiceRequest& req, DeadlineSessionState& state) {
    const protocol::RenderSettings& s = req.settings;
    const auto& volume = req.scene->scene->data().volume;
    const double step = s.volume_step.value_or(1.0);
    const bool new_scene = state.scene != req.scene;
    const bool tf_changed = !state.volume_style || new_scene || state.tf_spec != s.transfer_function;
    if (!tf_changed && state.volume_step == step) return;
    const TransferFunction tf =
        s.transfer_function ? to_transfer_function(*s.transfer_function) : default_volume_style()->tf();
    VolumeStyleOptions vo;
    vo.step = float(step);
    state.volume_style = std::make_shared<const VolumeStyle>(tf, vo);
    if (tf_changed) {
      if (new_scene) state.volume_features.reset();
      if (!is_default_tf(s.transfer_function)) {
        if (!state.volume_features) state.volume_features = std::make_unique<VolumeFeatureUpdater>(volume);
        state.volume_features->set_transfer_function(tf);
      }
    }
    state.tf_spec = s.transfer_function;
    state.volume_step = step;
  }

  // A new scene, new shading, or new lines for the scene: a new session state.
  void ensure_session(const ServiceRequest& req, DeadlineSessionState& state) {
    const protocol::RenderSettings& s = req.settings;
    ShadingSettings shading = requested_look(s);
    std::shared_ptr<const FeatureCache> features = req.scene->features;
    if (req.scene->scene->data().volume) {
      update_volume(req, state);
      shading.volume = state.volume_style;
      if (!is_default_tf(s.transfer_function) && state.volume_features) {
        auto built = state.volume_features->current();
        // Until the first rebuild for this function is done, the lines the session had.
        features = built ? built : (state.features ? state.features : features);
      }
    }
    if (!state.session || state.scene != req.scene || !same_shading(state.shading, shading) ||
        state.features != features) {
      // Calibrate once per viewer; a replacement session (new lines, new shading) starts
      // from what the last one learnt, so the switch costs no frame its deadline.
      SessionOptions options;
      options.reuse_samples = sample_reuse_ && !state.still;  // --sample-reuse (reuse/reproject.h)
      if (state.still) {
        options.reserve_margin = kStillReserveMargin;
        options.reserve_min_margin_ns = kStillMinMarginNs;
        options.lattice_into_margin = false;
        options.least_lattice_part = kStillLeastLatticePart;
      }
      if (state.session) options.initial_reserve_ns = state.session->post_trace_bound_ns();
      {
        std::lock_guard<std::mutex> lock(learn_mutex_);
        if (auto it = scene_cost_.find(req.scene->name); it != scene_cost_.end())
          options.initial_plan_ns = it->second.fixed.plan_ns(req.width, req.height);
      }
      // What the frames of this scene, look and size taught the process, from any session
      // or still: a new session plans its first view as the last one's next would be.
      options.costs = learnt_costs(req, options);
      const bool calibrate = !state.session && !(options.costs && options.costs->post_trace_measured[0]);
      state.session = std::make_unique<FrameSession>(req.scene->scene, features, shading, steady_clock_source(), options);
      if (calibrate) {  // on the frame thread between frames, not on a core another session's frame is using
        FrameSession& session = *state.session;
        scheduler_.submit(steady_now_ns() + ms_to_ns(1000.0),
                          [&session, &req] { session.calibrate(req.width, req.height, ImageFormat::Jpeg); })
            .get();
      }
      state.scene = req.scene;
      state.width = req.width;
      state.height = req.height;
      state.shading = shading;
      state.features = features;
    }
  }

  static AdaptiveSettings adaptive_settings(const protocol::RenderSettings& s, bool volume_scene) {
    AdaptiveSettings a;
    a.alpha = default_priority_map(volume_scene);
    if (s.alpha) {
      const auto& v = *s.alpha;
      a.alpha = PriorityMap{float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]), float(v[5])};
    }
    if (s.features)
      for (int i = 0; i < kFeatureTypeCount; ++i)
        if (auto it = s.features->find(to_string(FeatureType(i))); it != s.features->end())
          a.features.p[size_t(i)] = float(it->second);
    return a;
  }

  // The look a frame's costs depend on besides its size: scene, sampling mode, shading and,
  // for a volume, its transfer function and step.
  static std::string look_key(const ServiceRequest& req) {
    const protocol::RenderSettings& s = req.settings;
    std::string key = req.scene->name;
    for (const std::string& part :
         {req.mode == FrameMode::Full ? std::string("full") : s.mode.value_or("adaptive"),
          s.shading.value_or(req.deadline_ms > 0.0 ? "fast" : "scivis"), std::to_string(s.ao_samples.value_or(-1))})
      key.append("|").append(part);
    if (req.scene->scene->data().volume) {
      const auto& tf = s.transfer_function;
      key.append("|").append(std::to_string(s.volume_step.value_or(1.0))).append("|");
      if (!tf) key.append(kDefaultTransferFunction);
      else if (tf->preset) key.append(*tf->preset);
      else key.append("custom:").append(tf->name);
    }
    return key;
  }
  static std::string size_key(int width, int height) {
    char key[32];
    std::snprintf(key, sizeof key, "@%dx%d", width, height);
    return key;
  }

  // One still session of `scene`'s default look at width x height and `deadline_ms`'s class,
  // warmed off the clock: calibrated in each encoding, then new views from several sides in
  // each, so its plan, lattice and reserves are measured warm before a still asks for them.
  // Returns its least frames as JPEG and as PNG, in ms.
  std::pair<double, double> warm_still_session(std::shared_ptr<const ResidentScene> scene, int width, int height,
                                              double deadline_ms) {
    ServiceRequest req;
    req.scene = scene;
    req.width = width;
    req.height = height;
    req.deadline_ms = deadline_ms;
    const std::string key = look_key(req) + size_key(width, height) + deadline_class(deadline_ms);
    std::unique_ptr<DeadlineSessionState> state = take_still_session(key);
    ensure_session(req, *state);
    FrameSession& session = *state->session;
    scheduler_.submit(steady_now_ns() + ms_to_ns(1000.0), [&session, width, height] {
      for (const ImageFormat f : {ImageFormat::Jpeg, ImageFormat::Png})
        if (!session.calibrated(f)) session.calibrate(width, height, f);
    }).get();
    // A new view of the orbit at `azimuth`, off the clock, in JPEG or (odd `i`) PNG.
    auto warm_view = [&](DeadlineSessionState& s, double azimuth, int i) {
      req.camera = to_engine_camera(protocol::OrbitCamera{azimuth, 20.0, 2.5, 40.0}, *scene->scene);
      req.settings.encoding = i % 2 ? protocol::Encoding::Png : protocol::Encoding::Jpeg;
      req.arrival_ns = 0;
      s.session->forget_view();
      render_frame(req, s, false);
    };
    for (int i = 0; i < 6; ++i) warm_view(*state, 60.0 * i, i);
    const std::pair<double, double> least{session.least_frame_ns(ImageFormat::Jpeg) / 1e6,
                                          session.least_frame_ns(ImageFormat::Png) / 1e6};
    // The class's other sessions, for stills that come at once: a session's first frame
    // touches its buffers for the first time and ran late (docs/results/2026-12-22-stills.md),
    // so each renders a view per encoding now, while the pool has room for them
    // (RendererOptions::still_memory_bytes bounds their memory).
    std::vector<std::unique_ptr<DeadlineSessionState>> more;
    for (size_t k = 1; k < kStillSessionsPerLook && still_pool_.has_room_for(k + 1, state->pixels()); ++k) {
      more.push_back(take_still_session(key));
      DeadlineSessionState& extra = *more.back();
      ensure_session(req, extra);
      for (int i = 0; i < 2; ++i) warm_view(extra, 90.0 * double(k) + 45.0 * i, i);
    }
    give_back_still_session(key, std::move(state));
    for (auto& extra : more) give_back_still_session(key, std::move(extra));
    return least;
  }

  // The deadlines whose classes start warm (the ones stills are asked for most).
  static constexpr double kWarmStillDeadlinesMs[] = {16.7, 33.3, 100.0};

  // Stills of one look and size keep a session per deadline class (a factor of two): what a
  // frame traces, and so what its reconstruction costs, follows its deadline (a long one
  // traces every pixel; docs/results/2026-12-22-stills.md), and each session's reserve
  // learns its own class's post-trace time.
  static std::string deadline_class(double deadline_ms) {
    char key[16] = "~none";
    if (deadline_ms > 0.0) std::snprintf(key, sizeof key, "~%d", int(std::floor(std::log2(deadline_ms))));
    return key;
  }

  // The costs a new session for `req` starts from: those learnt at its size, else those of
  // the nearest size of the same look, scaled by the pixels; none before any frame of it.
  std::optional<FrameCosts> learnt_costs(const ServiceRequest& req, const SessionOptions& options) {
    std::lock_guard<std::mutex> lock(learn_mutex_);
    const auto look = learnt_.find(look_key(req));
    if (look == learnt_.end() || look->second.empty()) return std::nullopt;
    const std::pair<int, int> size{req.width, req.height};
    if (auto it = look->second.find(size); it != look->second.end()) return it->second;
    const double pixels = double(req.width) * double(req.height);
    const auto ratio_to = [pixels](const std::pair<int, int>& s) { return pixels / (double(s.first) * s.second); };
    const auto* nearest = &*look->second.begin();
    for (const auto& entry : look->second)
      if (std::abs(std::log(ratio_to(entry.first))) < std::abs(std::log(ratio_to(nearest->first)))) nearest = &entry;
    const double ratio = ratio_to(nearest->first);
    return scale_costs(nearest->second, ratio, options.reserve_margin, options.reserve_min_margin_ns);
  }
  void remember_costs(const ServiceRequest& req, const FrameSession& session) {
    FrameCosts costs = session.costs();
    std::lock_guard<std::mutex> lock(learn_mutex_);
    learnt_[look_key(req)][{req.width, req.height}] = std::move(costs);
  }

  static ImageFormat format_of(const ServiceRequest& req) {
    return req.settings.encoding.value_or(protocol::Encoding::Jpeg) == protocol::Encoding::Png ? ImageFormat::Png
                                                                                              : ImageFormat::Jpeg;
  }

  // A deadline that not even the least frame of the view meets, after the time the request
  // has already waited, is refused with the least that would do.
  static void refuse_unmeetable(const ServiceRequest& req, ImageFormat format, const FrameSession::LeastFrame& least,
                                FrameSession& session) {
    if (!(least.total_ns() > 0.0)) return;  // nothing measured yet: nothing to refuse on
    const double least_ns = least.total_ns() + req.delivery_ms * 1e6;
    const int64_t now = steady_now_ns();
    const double waited_ns = req.arrival_ns > 0 ? double(std::max<int64_t>(0, now - req.arrival_ns)) : 0.0;
    if (waited_ns + least_ns <= ms_to_ns(req.deadline_ms)) return;
    const double least_ms = std::ceil((waited_ns + least_ns) / 1e5) / 10.0;
    char what[360];
    std::snprintf(what, sizeof what,
                  "a %dx%d %s frame of this view takes at least %.1f ms here (%.1f ms waited, the coarsest plan "
                  "%.1f ms, the base lattice's least part in the coarse look %.1f ms, reconstruction and encoding "
                  "%.1f ms, sending it %.1f ms); %.1f ms were asked for",
                  req.width, req.height, format == ImageFormat::Png ? "PNG" : "JPEG", least_ms, waited_ns / 1e6,
                  least.plan_ns / 1e6, least.lattice_ns / 1e6, least.post_ns / 1e6, req.delivery_ms,
                  req.deadline_ms);
    session.fade_least_frame(kRefusalFade);
    throw DeadlineTooShort(least_ms, what);
  }

  // A still between admission and its frame's end, in the stills' EDF test (StillQueue).
  struct Waiting {
    StillQueue& queue;
    StillQueue::Ticket ticket;
    Waiting(StillQueue& q, int64_t due_ns, double least_ns, double hold_ns) : queue(q) {
      const auto t = q.admit(steady_now_ns(), due_ns, least_ns, hold_ns);
      if (!t) throw StillsBusy("the stills already waiting leave no room for this one before its deadline; retry later");
      ticket = *t;
    }
    ~Waiting() { queue.release(ticket); }
  };
  static constexpr int kViewerStillSpp = 16;  // PROTOCOL.md's default for `spp`
  StillQueue stills_waiting_;
  const bool sample_reuse_;  // streams start each new view from their last view's samples

  // Warm sessions for stills, by look and size: a still takes one (or a new one, seeded from
  // what its look learnt) and gives it back, up to RendererOptions::still_memory_bytes kept.
  std::unique_ptr<DeadlineSessionState> take_still_session(const std::string& key) {
    if (auto state = still_pool_.take(key)) return state;
    auto state = std::unique_ptr<DeadlineSessionState>(static_cast<DeadlineSessionState*>(new_session_state().release()));
    state->still = true;
    return state;
  }

  void give_back_still_session(const std::string& key, std::unique_ptr<DeadlineSessionState> state) {
    if (state->session) still_pool_.give_back(key, std::move(state));
  }

  // Keeps the admission cost model current: fixed per-pixel work and per-ray cost, from
  // frames that planned a new view (refinement frames carry no planning cost).
  void learn(const FrameStats& st, const std::string& scene, int width, int height, double pixel_cost) {
    if (st.refined || st.rays_this_frame == 0) return;
    const double pixels = double(width) * double(height);
    CostModel m = admission_.model();
    const double plan = st.plan_ms * 1e6 / pixels;
    const double post = (st.reconstruct_ms + st.display_ms + st.encode_ms) * 1e6 / pixels;
    const double per_ray = st.trace_ms * 1e6 / double(st.rays_this_frame) / std::max(1.0, pixel_cost);
    std::lock_guard<std::mutex> lock(learn_mutex_);
    const double weight = frames_learnt_++ == 0 ? 1.0 : 0.2;
    m.ns_per_ray += weight * (per_ray - m.ns_per_ray);
    // Costs by the scale the frame planned at: a session's next admission reckons with the
    // scale its own deadline affords.
    m.fixed.learn(st.featurebuf_scale, plan, post, weight);
    admission_.set_model(m);
    if (!scene.empty()) scene_cost_[scene].fixed.learn(st.featurebuf_scale, plan, post, 0.2);
  }

  AdmissionControl admission_;
  FrameScheduler scheduler_;
  std::atomic<uint64_t> next_id_{1};
  std::mutex learn_mutex_;
  size_t frames_learnt_ = 0;
  // Per scene: its fixed costs by plan scale (calibrated, then learnt from its frames), and
  // its least frame's fixed and per-ray costs (calibrated; 0: the model's).
  struct SceneCost {
    FixedCosts fixed;
    double coarsest_fixed_ns_per_pixel = 0, coarse_ns_per_ray = 0;
  };
  std::map<std::string, SceneCost> scene_cost_;
  // What every frame rendered taught, by look_key() and frame size (the last frame's session).
  std::map<std::string, std::map<std::pair<int, int>, FrameCosts>> learnt_;
  // Idle still sessions by look, size and deadline class. Four a key serve four stills at
  // once; RendererOptions::still_memory_bytes bounds their memory.
  static constexpr size_t kStillSessionsPerLook = 4;
  // A still's reserve margin, as a share of the median post-trace time (a stream's is 0.5):
  // each still is a new view, whose reconstruction and encoding vary more from one to the
  // next than a stream's frames do, and a late still has no next frame to make up for it.
  static constexpr double kStillReserveMargin = 1.0;
  static constexpr int64_t kStillMinMarginNs = 2'500'000;
  // One lattice point in 16 goes out whatever the clock says (a stream's: 1 in 4): short of
  // time, a CT view's forced quarter of its lattice alone ran the frame past its deadline.
  static constexpr size_t kStillLeastLatticePart = 16;
  // What each refusal lowers the least frame's measured parts by (FrameSession::fade_least_frame).
  static constexpr double kRefusalFade = 0.98;
  StillSessionPool<DeadlineSessionState> still_pool_;
};

}  // namespace

std::unique_ptr<FrameRenderer> make_default_renderer(const RendererOptions& options) {
  return std::make_unique<DeadlineFrameRenderer>(options);
}

Camera to_engine_camera(const protocol::CameraSpec& spec, const Scene& scene) {
  Camera camera;
  if (const auto* o = std::get_if<protocol::OrbitCamera>(&spec)) {
    camera = orbit_camera(scene.bounds(), Orbit{float(o->azimuth), float(o->elevation), float(o->distance)},
                          float(o->fov));
  } else {
    const auto& l = std::get<protocol::LookAtCamera>(spec);
    camera.eye = glm::vec3(float(l.eye[0]), float(l.eye[1]), float(l.eye[2]));
    camera.target = glm::vec3(float(l.target[0]), float(l.target[1]), float(l.target[2]));
    camera.up = glm::vec3(float(l.up[0]), float(l.up[1]), float(l.up[2]));
    camera.vfov_deg = float(l.fov);
  }
  validate_camera(camera);
  return camera;
}

}  // namespace hardline
