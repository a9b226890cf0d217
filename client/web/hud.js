// The numbers a person judges the stream by, and the same numbers for tests and measurements
// (window.hardlineStats). Every value is measured in this page or read from the frame header;
// nothing is estimated.

export function percentile(values, p) {
  if (!values.length) return NaN;
  const s = [...values].sort((a, b) => a - b);
  const i = Math.min(s.length - 1, Math.max(0, Math.ceil((p / 100) * s.length) - 1));
  return s[i];
}

export class Stats {
  constructor() {
    this.reset();
    this.framesReceived = 0;
    this.framesDisplayed = 0;
    this.decodeErrors = 0;
    this.lateTotal = 0;
  }

  // Starts a measurement window (the totals above keep counting).
  reset() {
    this.since = performance.now();
    this.received = 0;       // frames received in the window
    this.displayed = 0;      // frames drawn in the window
    this.late = 0;           // frames the server flagged late (frame time > deadline)
    this.deadlineFrames = 0; // frames that had a deadline (pass 0 / moving camera)
    this.latencies = [];     // input -> display, ms, one per camera change shown
    this.frameMs = [];       // server frame time, ms
    this.intervals = [];     // time between displayed frames, ms
    this.lastDisplayAt = null;
    this.displayTimes = [];  // for the sliding displayed-fps
  }

  onReceive(header) {
    this.framesReceived++;
    this.received++;
    if (header.deadline_ms > 0) this.deadlineFrames++;
    if (header.late) { this.late++; this.lateTotal++; }
    this.frameMs.push(header.frame_ms);
    if (this.frameMs.length > 100000) this.frameMs.shift();
    this.lastHeader = header;
  }

  onDisplay(now, latencyMs) {
    this.framesDisplayed++;
    this.displayed++;
    if (latencyMs !== undefined) this.latencies.push(latencyMs);
    if (this.lastDisplayAt !== null) this.intervals.push(now - this.lastDisplayAt);
    this.lastDisplayAt = now;
    this.displayTimes.push(now);
    while (this.displayTimes.length && this.displayTimes[0] < now - 1000) this.displayTimes.shift();
    this.lastLatency = latencyMs ?? this.lastLatency;
  }

  // Frames drawn in the last second (0 when the image is still: a converged view sends nothing).
  displayedFps(now = performance.now()) {
    while (this.displayTimes.length && this.displayTimes[0] < now - 1000) this.displayTimes.shift();
    return this.displayTimes.length;
  }

  summary(targetFps) {
    const elapsed = (performance.now() - this.since) / 1000;
    const budget = 1000 / targetFps;
    return {
      seconds: elapsed,
      frames_received: this.received,
      frames_displayed: this.displayed,
      displayed_fps: elapsed > 0 ? this.displayed / elapsed : 0,
      late_frames: this.late,
      late_share: this.received ? this.late / this.received : 0,
      latency_ms: { p50: percentile(this.latencies, 50), p99: percentile(this.latencies, 99),
        max: this.latencies.length ? Math.max(...this.latencies) : NaN, n: this.latencies.length },
      server_frame_ms: { p50: percentile(this.frameMs, 50), p99: percentile(this.frameMs, 99) },
      display_interval_ms: { p50: percentile(this.intervals, 50), p99: percentile(this.intervals, 99) },
      // Displayed frames that came more than half a frame later than the target rate allows.
      stutter_share: this.intervals.length ? this.intervals.filter((d) => d > 1.5 * budget).length / this.intervals.length : 0,
    };
  }
}

const fmt = (v, digits = 1) => (Number.isFinite(v) ? v.toFixed(digits) : '–');

export class Hud {
  constructor(doc = document) {
    const $ = (id) => doc.getElementById(id);
    this.el = {
      fps: $('hud-fps'), target: $('hud-target'), frame: $('hud-frame'), deadline: $('hud-deadline'),
      traced: $('hud-traced'), late: $('hud-late'), frames: $('hud-frames'), latency: $('hud-latency'),
      latency99: $('hud-latency99'), pass: $('hud-pass'),
    };
    this.lastUpdate = 0;
  }

  // Called once per animation frame; repaints at most 4 times a second so numbers are readable.
  update(stats, targetFps, now = performance.now()) {
    if (now - this.lastUpdate < 250) return;
    this.lastUpdate = now;
    const e = this.el, h = stats.lastHeader;
    e.fps.textContent = String(stats.displayedFps(now));
    e.target.textContent = fmt(targetFps, 0);
    e.frames.textContent = String(stats.framesReceived);
    e.late.textContent = String(stats.lateTotal ?? 0);
    e.late.className = (stats.lateTotal ?? 0) > 0 ? 'late' : '';
    const recent = stats.latencies.slice(-120);
    e.latency.textContent = fmt(stats.lastLatency, 0);
    e.latency99.textContent = fmt(percentile(recent, 99), 0);
    if (!h) return;
    e.frame.textContent = fmt(h.frame_ms);
    e.frame.className = h.late ? 'late' : '';
    e.deadline.textContent = h.deadline_ms > 0 ? `${fmt(h.deadline_ms)} ms` : 'none: refining';
    e.traced.textContent = fmt(h.traced_share * 100);
    if (h.converged) { e.pass.textContent = `converged (pass ${h.pass}): clean image`; e.pass.className = 'ok'; }
    else if (h.refine) { e.pass.textContent = `refining, pass ${h.pass}`; e.pass.className = ''; }
    else { e.pass.textContent = 'moving: on time first'; e.pass.className = ''; }
  }
}
