// Pure helpers of the page (no DOM, no WebGL): timeline geometry, the beat/thala grid, the
// player's clock, violation marks. Unit-tested with Vitest (web/test/logic.test.ts).
import type { Mark, Section } from "./types";

/** Horizontal mapping of the timeline: seconds <-> pixels. */
export interface View {
  x0: number; // pixel of time t0
  width: number; // pixels from t0 to t1
  t0: number;
  t1: number;
}

export function timeToX(t: number, v: View): number {
  const span = v.t1 - v.t0;
  return span > 0 ? v.x0 + ((t - v.t0) / span) * v.width : v.x0;
}

export function xToTime(x: number, v: View): number {
  const span = v.t1 - v.t0;
  const t = v.width > 0 ? v.t0 + ((x - v.x0) / v.width) * span : v.t0;
  return Math.min(v.t1, Math.max(v.t0, t));
}

/** The frame shown at time t (clamped into the dance). */
export function frameAt(t: number, fps: number, frames: number): number {
  if (frames <= 0) return 0;
  return Math.min(frames - 1, Math.max(0, Math.floor(t * fps + 1e-6)));
}

/** Index (into sections) of the section under time t, or -1. */
export function sectionAt(sections: Section[], t: number): number {
  for (let i = 0; i < sections.length; i++) {
    const s = sections[i];
    if (t >= s.start_s && t < s.end_s) return i;
  }
  return sections.length > 0 && t >= sections[sections.length - 1].end_s ? sections.length - 1 : -1;
}

/** The score's sections only (the lead-in before a song's first sam is not editable). */
export function editable(sections: Section[]): Section[] {
  return sections.filter((s) => s.order !== undefined);
}

/**
 * Where a section dragged from `from` lands when dropped at time t: the order (0-based) among the
 * editable sections, after removal of the dragged one. Dropping on the left half of a section
 * puts it before that section, on the right half after it.
 */
export function dropOrder(sections: Section[], from: number, t: number): number {
  const ed = editable(sections);
  let to = 0;
  for (const s of ed) {
    const mid = 0.5 * (s.start_s + s.end_s);
    if (t >= mid) to = (s.order as number) + 1;
  }
  if (to > from) to -= 1;
  return Math.max(0, Math.min(ed.length - 1, to));
}

/** Length in beats a section trimmed to end at time t gets (at least 1), from the beat grid. */
export function trimBeats(section: Section, t: number, beatTimes: number[]): number {
  const start = section.start_beat ?? 0;
  let beat = start + 1;
  for (let b = start + 1; b < beatTimes.length; b++) {
    if (Math.abs(beatTimes[b] - t) < Math.abs(beatTimes[beat] - t)) beat = b;
  }
  if (beatTimes.length > 1 && t > beatTimes[beatTimes.length - 1]) {
    const period = beatTimes[beatTimes.length - 1] - beatTimes[beatTimes.length - 2];
    beat = beatTimes.length - 1 + Math.round((t - beatTimes[beatTimes.length - 1]) / period);
  }
  return Math.max(1, beat - start);
}

export type GridLevel = "sam" | "anga" | "beat";

export interface GridLine {
  t: number;
  beat: number;
  level: GridLevel;
}

/** Grid lines of the beat clock: every beat, the anga boundaries and each cycle's sam. */
export function gridLines(beatTimes: number[], beatsPerCycle: number, angas: number[]): GridLine[] {
  const starts = new Set<number>();
  let acc = 0;
  for (const a of angas) {
    starts.add(acc % Math.max(1, beatsPerCycle));
    acc += a;
  }
  const out: GridLine[] = [];
  for (let b = 0; b < beatTimes.length; b++) {
    const inCycle = beatsPerCycle > 0 ? b % beatsPerCycle : b;
    const level: GridLevel = inCycle === 0 ? "sam" : starts.has(inCycle) ? "anga" : "beat";
    out.push({ t: beatTimes[b], beat: b, level });
  }
  return out;
}

/** Bodies to colour at time t, with the worst kind for each (collision above limits). */
export function activeMarks(marks: Mark[], t: number, minShow = 0.15): Map<number, string> {
  const out = new Map<number, string>();
  for (const m of marks) {
    const end = Math.max(m.end, m.start + minShow);
    if (t >= m.start && t <= end) {
      for (const b of m.bodies) {
        if (out.get(b) !== "collision") out.set(b, m.kind);
      }
    }
  }
  return out;
}

/** The playhead's clock: play/pause, speed, a loop region; advanced by tick(seconds of wall time). */
export class Player {
  t = 0;
  playing = false;
  speed = 1;
  loop: [number, number] | null = null;
  constructor(public duration: number) {}

  seek(t: number): void {
    this.t = Math.min(this.duration, Math.max(0, t));
  }

  tick(dt: number): number {
    if (!this.playing) return this.t;
    let t = this.t + dt * this.speed;
    if (this.loop !== null) {
      const [a, b] = this.loop;
      if (b > a && (t >= b || t < a)) t = a + ((((t - a) % (b - a)) + (b - a)) % (b - a));
    } else if (t >= this.duration) {
      t = this.duration;
      this.playing = false;
    }
    this.t = t;
    return t;
  }

  toggle(): void {
    if (!this.playing && this.loop === null && this.t >= this.duration) this.t = 0;
    this.playing = !this.playing;
  }
}

/** Bounds (x0, y0, x1, y1) of every confident keypoint of every frame: the stick figure's fixed frame. */
export function keypointBounds(kp: Float32Array): [number, number, number, number] {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (let i = 0; i + 2 < kp.length; i += 3) {
    if (kp[i + 2] <= 0) continue;
    x0 = Math.min(x0, kp[i]);
    x1 = Math.max(x1, kp[i]);
    y0 = Math.min(y0, kp[i + 1]);
    y1 = Math.max(y1, kp[i + 1]);
  }
  if (!Number.isFinite(x0)) return [-1, -1, 1, 1];
  return [x0, y0, x1, y1];
}

/** A WebGL renderer that draws on the CPU (no GPU): SwiftShader, llvmpipe, softpipe, Microsoft's
 * Basic Render Driver. Antialiasing and a high pixel ratio cost it most of its frame rate. */
export function isSoftwareRenderer(name: string): boolean {
  return /swiftshader|llvmpipe|softpipe|software|basic render/i.test(name);
}

export type Quality = "high" | "low";

/** The 3-D view's quality: `?quality=high|low` as asked, else low on a software renderer
 * (antialiasing off, pixel ratio 1), high elsewhere. */
export function chooseQuality(asked: string | null, renderer: string): Quality {
  if (asked === "high" || asked === "low") return asked;
  return isSoftwareRenderer(renderer) ? "low" : "high";
}

/** Frame index and the fraction of the way to the next frame at time t (the playback between two
 * frames of the dance, as the robot's own controller interpolates them). */
export function framePosition(t: number, fps: number, frames: number): [number, number] {
  const f = frameAt(t, fps, frames);
  if (f >= frames - 1) return [f, 0];
  return [f, Math.min(1, Math.max(0, t * fps - f))];
}
