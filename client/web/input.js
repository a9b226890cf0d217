// Orbit, pan and zoom by mouse, wheel and touch (pointer events). The camera is kept as a
// target, azimuth/elevation (degrees, as PROTOCOL.md's orbit) and a distance in world units,
// and sent as a look-at CAMERA, so panning can move the target off the bounding-box centre.

const DEG = Math.PI / 180;

export class OrbitCamera {
  constructor() {
    this.fov = 40;
    this.home = null;
    this.setBounds({ lo: [-1, -1, -1], hi: [1, 1, 1] });
  }

  // The scene's bounds (welcome.bounds): home view = PROTOCOL.md's default orbit (30, 20, 2.5).
  setBounds(bounds) {
    const lo = bounds.lo, hi = bounds.hi;
    const center = [0, 1, 2].map((i) => (lo[i] + hi[i]) / 2);
    const radius = Math.max(1e-6, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
    this.radius = radius;
    this.home = { target: center, azimuth: 30, elevation: 20, distance: 2.5 * radius };
    this.reset();
  }

  reset() {
    this.target = [...this.home.target];
    this.azimuth = this.home.azimuth;
    this.elevation = this.home.elevation;
    this.distance = this.home.distance;
  }

  // Unit vectors: from the target to the eye, camera right, camera up.
  basis() {
    const az = this.azimuth * DEG, el = this.elevation * DEG;
    const dir = [Math.cos(el) * Math.sin(az), Math.sin(el), Math.cos(el) * Math.cos(az)];
    const right = [Math.cos(az), 0, -Math.sin(az)];
    // up = dir x right, normalised (right is unit and orthogonal to dir).
    const up = [
      dir[1] * right[2] - dir[2] * right[1],
      dir[2] * right[0] - dir[0] * right[2],
      dir[0] * right[1] - dir[1] * right[0],
    ];
    return { dir, right, up };
  }

  orbit(dAzimuthDeg, dElevationDeg) {
    this.azimuth = ((this.azimuth + dAzimuthDeg) % 360 + 360) % 360;
    this.elevation = Math.max(-89, Math.min(89, this.elevation + dElevationDeg));
  }

  // Moves the target by a screen-space offset given as a share of the view height.
  pan(dxShare, dyShare) {
    const { right, up } = this.basis();
    const h = 2 * this.distance * Math.tan((this.fov * DEG) / 2);
    for (let i = 0; i < 3; ++i) this.target[i] += (-dxShare * right[i] + dyShare * up[i]) * h;
  }

  zoom(factor) {
    this.distance = Math.max(this.radius * 0.05, Math.min(this.radius * 1000, this.distance * factor));
  }

  // The look-at CAMERA of PROTOCOL.md.
  toProtocol() {
    const { dir } = this.basis();
    const eye = this.target.map((t, i) => t + dir[i] * this.distance);
    return { eye, target: [...this.target], up: [0, 1, 0], fov: this.fov };
  }
}

// Wires pointer and wheel events on `element` to `camera`; `onChange` is called after every
// change (the caller decides when to send: at most once per displayed frame).
export function attachControls(element, camera, onChange) {
  const pointers = new Map(); // pointerId -> {x, y}
  let last = null;            // previous centroid / spread for multi-touch
  const height = () => Math.max(1, element.clientHeight);

  const centroid = () => {
    const ps = [...pointers.values()];
    const x = ps.reduce((s, p) => s + p.x, 0) / ps.length;
    const y = ps.reduce((s, p) => s + p.y, 0) / ps.length;
    const spread = ps.length > 1 ? Math.hypot(ps[0].x - ps[1].x, ps[0].y - ps[1].y) : 0;
    return { x, y, spread, n: ps.length };
  };

  element.addEventListener('pointerdown', (e) => {
    element.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY, button: e.button });
    last = centroid();
    element.classList.add('dragging');
    e.preventDefault();
  });
  element.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    p.x = e.clientX;
    p.y = e.clientY;
    const c = centroid();
    if (!last || c.n !== last.n) { last = c; return; }
    const dx = c.x - last.x, dy = c.y - last.y;
    if (c.n >= 2) {
      // Two fingers: pinch zooms, moving together pans.
      if (last.spread > 0 && c.spread > 0) camera.zoom(last.spread / c.spread);
      camera.pan(dx / height(), dy / height());
    } else if (p.button === 2 || p.button === 1 || e.shiftKey) {
      camera.pan(dx / height(), dy / height());
    } else {
      camera.orbit(-dx * 0.4, dy * 0.4);
    }
    last = c;
    onChange();
  });
  const up = (e) => {
    pointers.delete(e.pointerId);
    last = pointers.size ? centroid() : null;
    if (!pointers.size) element.classList.remove('dragging');
  };
  element.addEventListener('pointerup', up);
  element.addEventListener('pointercancel', up);
  element.addEventListener('contextmenu', (e) => e.preventDefault());
  element.addEventListener('wheel', (e) => {
    e.preventDefault();
    const lines = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? 400 : 1;
    camera.zoom(Math.exp(e.deltaY * lines * 0.0015));
    onChange();
  }, { passive: false });
  element.addEventListener('dblclick', () => { camera.reset(); onChange(); });
  element.addEventListener('keydown', (e) => {
    const step = e.shiftKey ? 15 : 5;
    const keys = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
    if (keys[e.key]) { camera.orbit(...keys[e.key]); onChange(); e.preventDefault(); }
    else if (e.key === '+' || e.key === '=') { camera.zoom(0.9); onChange(); }
    else if (e.key === '-') { camera.zoom(1 / 0.9); onChange(); }
    else if (e.key === 'Home') { camera.reset(); onChange(); }
  });
}
