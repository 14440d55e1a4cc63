// The timeline: the score's sections as blocks, the song's waveform, the beat and thala grid, the
// feasibility marks, the joint traces (expandable) and the playhead. Drawn on one canvas; a block
// can be dragged to a new place, its right edge dragged to trim it; a click elsewhere seeks.
import { dropOrder, gridLines, timeToX, trimBeats, xToTime, type View } from "./logic";
import type { Mark, Section, Song, Timeline } from "./types";

const KIND_COLOURS: Record<string, string> = {
  adavu: "#2f6f9f",
  generate: "#7a4fb0",
  clip: "#2f8f5f",
  pose: "#6f6f3f",
  hold: "#555c66",
  rest: "#444a52",
  "lead-in": "#30343a",
  choreography: "#2f6f9f",
  poses: "#2f6f9f",
};

export interface TimelineEvents {
  seek(t: number): void;
  select(order: number | null): void;
  move(from: number, to: number): void;
  trim(order: number, beats: number): void;
}

interface Rows {
  ruler: [number, number];
  blocks: [number, number];
  wave: [number, number];
  marks: [number, number];
  traces: [number, number];
}

export class TimelineView {
  timeline: Timeline | null = null;
  song: Song | null = null;
  marks: Mark[] = [];
  joints: Float32Array | null = null;
  jointNames: string[] = [];
  lower: number[] = [];
  upper: number[] = [];
  jointsFps = 30;
  expanded = false;
  selected: number | null = null;
  loop: [number, number] | null = null;
  private t = 0;
  private ctx: CanvasRenderingContext2D;
  private drag: { kind: "move" | "trim" | "seek"; order: number; x: number; moved: boolean } | null = null;
  private dragX = 0;
  /** Wall-clock time (performance.now) of the last redraw of the sections: what the edit bench reads. */
  lastDraw = 0;
  private dirty = true;
  /** The zoomed stretch of the timeline [t0, t1] s, or null: the whole piece. */
  span: [number, number] | null = null;
  private cache = document.createElement("canvas");

  constructor(
    private canvas: HTMLCanvasElement,
    private events: TimelineEvents,
  ) {
    this.ctx = canvas.getContext("2d") as CanvasRenderingContext2D;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.movePointer(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    canvas.addEventListener("dblclick", () => {
      this.span = null;
      this.invalidate();
      this.draw();
    });
  }

  /** Zoom (wheel) around the pointer, pan (shift + wheel); a double click shows the whole piece. */
  private wheel(e: WheelEvent): void {
    if (!this.timeline) return;
    e.preventDefault();
    const dur = Math.max(this.timeline.duration, 1e-3);
    const v = this.view();
    const [x] = this.pos(e as unknown as PointerEvent);
    const at = xToTime(x, v);
    let [a, b] = [v.t0, v.t1];
    if (e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY)) {
      const shift = ((e.shiftKey ? e.deltaY : e.deltaX) / 500) * (b - a);
      a += shift;
      b += shift;
    } else {
      const f = Math.exp(e.deltaY / 500);
      const width = Math.min(dur, Math.max(1, (b - a) * f));
      a = at - ((at - a) / (b - a)) * width;
      b = a + width;
    }
    if (a < 0) [a, b] = [0, b - a];
    if (b > dur) [a, b] = [Math.max(0, a - (b - dur)), dur];
    this.span = b - a >= dur - 1e-6 ? null : [a, b];
    this.invalidate();
    this.draw();
  }

  private get dpr(): number {
    return window.devicePixelRatio || 1;
  }

  rows(): Rows {
    const d = this.dpr;
    const ruler: [number, number] = [0, 18 * d];
    const blocks: [number, number] = [ruler[1], ruler[1] + 44 * d];
    const wave: [number, number] = this.song?.song ? [blocks[1], blocks[1] + 40 * d] : [blocks[1], blocks[1]];
    const marks: [number, number] = [wave[1], wave[1] + 12 * d];
    const traces: [number, number] = [marks[1], marks[1] + (this.expanded ? 140 * d : 0)];
    return { ruler, blocks, wave, marks, traces };
  }

  /** CSS height the canvas needs. */
  cssHeight(): number {
    return this.rows().traces[1] / this.dpr + 4;
  }

  view(): View {
    const d = this.dpr;
    const dur = this.timeline?.duration ?? 1;
    const [t0, t1] = this.span ?? [0, Math.max(dur, 1e-3)];
    return { x0: 8 * d, width: this.canvas.width - 16 * d, t0, t1 };
  }

  /** Canvas-pixel rectangle [x, y, w, h] of the block of the section with this order (for tests). */
  blockRect(order: number): [number, number, number, number] | null {
    const s = this.timeline?.sections.find((x) => x.order === order);
    if (!s) return null;
    const v = this.view();
    const [y0, y1] = this.rows().blocks;
    const a = timeToX(s.start_s, v), b = timeToX(s.end_s, v);
    return [a, y0 + 2, b - a, y1 - y0 - 4];
  }

  setTime(t: number): void {
    this.t = t;
    this.draw();
  }

  private pos(e: PointerEvent): [number, number] {
    const r = this.canvas.getBoundingClientRect();
    return [((e.clientX - r.left) / r.width) * this.canvas.width, ((e.clientY - r.top) / r.height) * this.canvas.height];
  }

  private hit(x: number, y: number): { section: Section; edge: boolean } | null {
    const tl = this.timeline;
    if (!tl) return null;
    const [y0, y1] = this.rows().blocks;
    if (y < y0 || y > y1) return null;
    const v = this.view();
    for (const s of tl.sections) {
      const a = timeToX(s.start_s, v), b = timeToX(s.end_s, v);
      if (x >= a && x <= b) return { section: s, edge: b - x < 6 * this.dpr };
    }
    return null;
  }

  private down(e: PointerEvent): void {
    const [x, y] = this.pos(e);
    const h = this.hit(x, y);
    this.canvas.setPointerCapture(e.pointerId);
    if (h && h.section.order !== undefined && this.timeline?.editable) {
      this.drag = { kind: h.edge ? "trim" : "move", order: h.section.order, x, moved: false };
      this.selected = h.section.order;
      this.events.select(h.section.order);
    } else {
      this.drag = { kind: "seek", order: -1, x, moved: false };
      this.events.seek(xToTime(x, this.view()));
    }
    this.dragX = x;
    this.draw();
  }

  private movePointer(e: PointerEvent): void {
    if (!this.drag) return;
    const [x] = this.pos(e);
    this.dragX = x;
    if (Math.abs(x - this.drag.x) > 3 * this.dpr) this.drag.moved = true;
    if (this.drag.kind === "seek") this.events.seek(xToTime(x, this.view()));
    this.draw();
  }

  private up(e: PointerEvent): void {
    const drag = this.drag;
    this.drag = null;
    if (!drag || !this.timeline) return;
    const [x] = this.pos(e);
    const t = xToTime(x, this.view());
    if (drag.kind === "move" && drag.moved) {
      const to = dropOrder(this.timeline.sections, drag.order, t);
      if (to !== drag.order) this.events.move(drag.order, to);
    } else if (drag.kind === "trim" && drag.moved) {
      const s = this.timeline.sections.find((q) => q.order === drag.order);
      if (s) {
        const beats = trimBeats(s, t, this.timeline.beat_times);
        if (beats !== s.beats) this.events.trim(drag.order, beats);
      }
    } else if (drag.kind !== "seek" && !drag.moved) {
      this.events.seek(t);
    }
    this.draw();
  }

  /** The sections, grid, waveform, marks or traces changed: redraw them at the next draw. */
  invalidate(): void {
    this.dirty = true;
  }

  /** The playhead over the cached static layer (redrawn when invalidated or while dragging). */
  draw(): void {
    const W = this.canvas.width, H = this.canvas.height, d = this.dpr;
    if (this.cache.width !== W || this.cache.height !== H) {
      this.cache.width = W;
      this.cache.height = H;
      this.dirty = true;
    }
    if (this.dirty || this.drag) {
      this.drawStatic(this.cache.getContext("2d") as CanvasRenderingContext2D);
      this.dirty = false;
      this.lastDraw = performance.now();
    }
    const c = this.ctx;
    c.clearRect(0, 0, W, H);
    c.drawImage(this.cache, 0, 0);
    const v = this.view();
    if (this.loop) {
      c.fillStyle = "rgba(88,166,255,0.12)";
      const a = timeToX(this.loop[0], v), b = timeToX(this.loop[1], v);
      c.fillRect(a, 0, b - a, H);
    }
    const x = timeToX(this.t, v);
    c.fillStyle = "#f85149";
    c.fillRect(x - d, 0, 2 * d, H);
  }

  private drawStatic(c: CanvasRenderingContext2D): void {
    const W = this.canvas.width, H = this.canvas.height, d = this.dpr;
    c.fillStyle = "#0f1115";
    c.fillRect(0, 0, W, H);
    const tl = this.timeline;
    if (!tl) return;
    const v = this.view();
    const rows = this.rows();
    // beat and thala grid, across every row
    const grid = gridLines(tl.beat_times, tl.beats_per_cycle, tl.angas);
    for (const g of grid) {
      const x = Math.round(timeToX(g.t, v)) + 0.5;
      c.strokeStyle = g.level === "sam" ? "#d29922" : g.level === "anga" ? "#6e7681" : "#30363d";
      c.lineWidth = g.level === "sam" ? 2 * d : d;
      c.beginPath();
      c.moveTo(x, g.level === "beat" ? rows.ruler[1] * 0.5 : 0);
      c.lineTo(x, H);
      c.stroke();
      if (g.level === "sam" && tl.beats_per_cycle > 0) {
        c.fillStyle = "#d29922";
        c.font = `${10 * d}px sans-serif`;
        c.fillText(String(g.beat / tl.beats_per_cycle + 1), x + 2 * d, 11 * d);
      }
    }
    // sections
    c.font = `${11 * d}px sans-serif`;
    const [by0, by1] = rows.blocks;
    for (const s of tl.sections) {
      const a = timeToX(s.start_s, v), b = timeToX(s.end_s, v);
      let dx = 0;
      if (this.drag?.kind === "move" && this.drag.moved && s.order === this.drag.order) dx = this.dragX - this.drag.x;
      c.globalAlpha = dx !== 0 ? 0.75 : 1;
      c.fillStyle = KIND_COLOURS[s.kind] ?? "#555";
      c.fillRect(a + 1 + dx, by0 + 2, Math.max(1, b - a - 2), by1 - by0 - 4);
      if (s.order !== undefined && s.order === this.selected) {
        c.strokeStyle = "#f0f6fc";
        c.lineWidth = 2 * d;
        c.strokeRect(a + 1 + dx, by0 + 2, Math.max(1, b - a - 2), by1 - by0 - 4);
      }
      c.save();
      c.beginPath();
      c.rect(a + dx, by0, b - a, by1 - by0);
      c.clip();
      c.fillStyle = "#f0f6fc";
      c.fillText(s.name + (s.mirror ? " ⇋" : ""), a + 5 * d + dx, by0 + 17 * d);
      c.fillStyle = "#c9d1d9";
      const sub = s.beats !== undefined ? `${s.beats} beats` : `${(s.end_s - s.start_s).toFixed(1)} s`;
      const laya = s.laya !== undefined ? ` · laya ${s.laya}` : "";
      c.fillText(sub + laya, a + 5 * d + dx, by0 + 32 * d);
      c.restore();
      c.globalAlpha = 1;
    }
    if (this.drag?.kind === "move" && this.drag.moved) {
      const to = dropOrder(tl.sections, this.drag.order, xToTime(this.dragX, v));
      const target = tl.sections.find((s) => s.order === (to > this.drag!.order ? to : to));
      if (target) {
        const x = to > this.drag.order ? timeToX(target.end_s, v) : timeToX(target.start_s, v);
        c.fillStyle = "#f0f6fc";
        c.fillRect(x - d, by0, 2 * d, by1 - by0);
      }
    }
    // waveform
    const song = this.song;
    if (song?.song && song.min && song.max && song.duration) {
      const [wy0, wy1] = rows.wave;
      const mid = 0.5 * (wy0 + wy1), amp = 0.5 * (wy1 - wy0) - 2 * d;
      c.fillStyle = "#3fb9a0";
      const n = song.min.length;
      for (let i = 0; i < n; i++) {
        const t = (i / n) * song.duration;
        const x = timeToX(t, v);
        if (x > W) break;
        const lo = song.min[i], hi = song.max[i];
        c.fillRect(x, mid - hi * amp, Math.max(1, W / n), Math.max(1, (hi - lo) * amp));
      }
    }
    // feasibility marks
    const [my0, my1] = rows.marks;
    for (const m of this.marks) {
      const a = timeToX(m.start, v), b = Math.max(a + 3 * d, timeToX(m.end, v));
      c.fillStyle = m.kind === "collision" ? "#ff1f1f" : "#ff8c00";
      c.fillRect(a, my0 + 2, b - a, my1 - my0 - 4);
    }
    // joint traces
    if (this.expanded && this.joints && this.jointNames.length) {
      const [ty0, ty1] = rows.traces;
      const J = this.jointNames.length;
      const T = Math.floor(this.joints.length / J);
      const step = Math.max(1, Math.floor(T / Math.max(1, v.width)));
      for (let j = 0; j < J; j++) {
        const lo = this.lower[j] ?? -Math.PI, hi = this.upper[j] ?? Math.PI;
        c.strokeStyle = `hsl(${(j * 360) / J}, 60%, 60%)`;
        c.lineWidth = d;
        c.beginPath();
        for (let i = 0; i < T; i += step) {
          const x = timeToX(i / this.jointsFps, v);
          const q = (this.joints[i * J + j] - lo) / Math.max(1e-6, hi - lo);
          const y = ty1 - 2 * d - q * (ty1 - ty0 - 4 * d);
          if (i === 0) c.moveTo(x, y);
          else c.lineTo(x, y);
        }
        c.stroke();
      }
    }
  }
}
