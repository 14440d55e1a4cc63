// robodance studio: the page. Wires the API, the 3-D robot, the stick figure, the timeline and
// the tools together. Everything it edits, renders or checks is done by the server (the same
// library as the CLI); the page only draws and asks.
import "./style.css";
import { Api, ApiError } from "./api";
import { activeMarks, chooseQuality, type Quality, editable, framePosition, Player } from "./logic";
import { rendererName, RobotView } from "./robot3d";
import { StickView } from "./stick";
import { TimelineView } from "./timeline";
import type { Rendered, RobotDesc, Timeline } from "./types";

const $ = <T extends HTMLElement>(id: string): T => document.getElementById(id) as T;

const params = new URLSearchParams(location.search);
const token = params.get("token") ?? "";
const api = new Api(token);
const status = $("status");
const player = new Player(0);

let desc: RobotDesc;
let robot: RobotView;
let stick: StickView;
let timeline: TimelineView;
let current: Timeline | null = null;
let rendered: Rendered | null = null;
let renderWanted = 0;
let shownFrame = -1;
let needDraw = true;

/** What the end-to-end tests and the bench read and drive. */
const hooks = {
  ready: false,
  rendering: false,
  /** The WebGL renderer and the 3-D view's quality (low on a software renderer unless ?quality=high). */
  renderer: "",
  quality: "high" as Quality,
  renderKey: "",
  frame: 0,
  drawn: 0,
  frameTimes: [] as number[],
  /** Milliseconds of script per drawn frame (3-D, stick figure, timeline), the last 1000. */
  costs: { robot: [] as number[], stick: [] as number[], timeline: [] as number[] },
  get timeline(): Timeline | null {
    return current;
  },
  get time(): number {
    return player.t;
  },
  seek(t: number): void {
    player.seek(t);
    needDraw = true;
  },
  play(on: boolean): void {
    player.playing = on;
  },
  blockCenter(order: number): [number, number] | null {
    const r = timeline.blockRect(order);
    if (!r) return null;
    const c = $("timeline").getBoundingClientRect();
    const s = c.width / $<HTMLCanvasElement>("timeline").width;
    return [c.left + (r[0] + r[2] / 2) * s, c.top + (r[1] + r[3] / 2) * s];
  },
  timelineDrawnAt(): number {
    return timeline.lastDraw;
  },
  /** Milliseconds from asking for an edit to the timeline drawn with its result (-1: refused). */
  async timeEdit(op: string, args: Record<string, unknown>): Promise<number> {
    const t0 = performance.now();
    const before = timeline.lastDraw;
    await edit(op, args);
    return timeline.lastDraw > before && status.className !== "error" ? timeline.lastDraw - t0 : -1;
  },
};
(window as unknown as { __studio: typeof hooks }).__studio = hooks;

function say(text: string, error = false): void {
  status.textContent = text;
  status.className = error ? "error" : "";
}

function fail(e: unknown): void {
  say(e instanceof Error ? e.message : String(e), true);
}

function selectedOrder(): number | null {
  return timeline.selected;
}

function showTimeline(t: Timeline): void {
  current = t;
  timeline.timeline = t;
  player.duration = t.duration;
  if (player.t > t.duration) player.seek(t.duration);
  if (timeline.selected !== null && timeline.selected >= editable(t.sections).length) timeline.selected = null;
  $("title").textContent = `${t.title} — ${t.path}${t.dirty ? " •" : ""}`;
  $<HTMLButtonElement>("undo").disabled = !t.can_undo;
  $<HTMLButtonElement>("redo").disabled = !t.can_redo;
  for (const id of ["duplicate", "delete", "mirror", "improvise", "another", "save", "apply"]) {
    $<HTMLButtonElement>(id).disabled = !t.editable;
  }
  updateLoop();
  inspector();
  resizeTimeline();
  timeline.invalidate();
  timeline.draw();
  if (t.message) say(t.message);
}

async function rerender(): Promise<void> {
  const ticket = ++renderWanted;
  hooks.rendering = true;
  $("rendering").hidden = false;
  try {
    const r = await api.render();
    if (ticket !== renderWanted) return;
    rendered = r;
    hooks.renderKey = r.meta.key;
    stick.fit(r.keypoints);
    stick.bones = r.meta.bones;
    timeline.marks = r.meta.marks;
    timeline.joints = r.joints;
    timeline.jointNames = r.meta.joints;
    timeline.jointsFps = r.meta.fps;
    timeline.invalidate();
    const feas = $("feasibility");
    feas.textContent = r.meta.feasible ? "feasible" : `${r.meta.marks.length} violation(s)`;
    feas.className = r.meta.feasible ? "ok" : "bad";
    feas.title = r.meta.summary;
    shownFrame = -1;
    needDraw = true;
  } catch (e) {
    if (ticket === renderWanted) fail(e);
  } finally {
    if (ticket === renderWanted) {
      hooks.rendering = false;
      $("rendering").hidden = true;
    }
  }
}

/** Edits in quick succession are rendered once, after the last (the timeline follows each at once). */
const RENDER_DEBOUNCE_MS = 500;
let renderTimer: number | undefined;

function scheduleRender(): void {
  ++renderWanted; // a render still on its way is out of date
  hooks.rendering = true;
  $("rendering").hidden = false;
  window.clearTimeout(renderTimer);
  renderTimer = window.setTimeout(() => void rerender(), RENDER_DEBOUNCE_MS);
}

async function change(p: Promise<Timeline>): Promise<void> {
  try {
    const t = await p;
    showTimeline(t);
    scheduleRender();
  } catch (e) {
    fail(e);
  }
}

function edit(op: string, args: Record<string, unknown>): Promise<void> {
  return change(api.edit(op, args));
}

function inspector(): void {
  const box = $("inspector");
  const o = selectedOrder();
  const s = current?.sections.find((x) => x.order === o);
  if (!s || !current?.editable) {
    box.hidden = true;
    return;
  }
  box.hidden = false;
  $("insp-name").textContent = `${(s.order ?? 0) + 1}. ${s.name} (${s.kind}${s.adavu ? ": " + s.adavu : ""})`;
  const isAdavu = s.kind === "adavu";
  $("adavu-fields").hidden = !isAdavu;
  $<HTMLSelectElement>("laya").value = String(s.laya ?? 1);
  $<HTMLSelectElement>("side").value = s.side ?? "both";
  $<HTMLInputElement>("beats").value = String(s.beats ?? 1);
  const cyc = current.beats_per_cycle > 0 && s.beats !== undefined ? s.beats / current.beats_per_cycle : 0;
  $<HTMLInputElement>("cycles").value = Number.isInteger(cyc) && cyc > 0 ? String(cyc) : "";
  $("seed-info").textContent = s.seed !== undefined ? `seed ${s.seed}` : "";
}

function updateLoop(): void {
  if (!$<HTMLInputElement>("loop").checked || !current) {
    player.loop = null;
  } else {
    const s = current.sections.find((x) => x.order === selectedOrder());
    player.loop = s ? [s.start_s, s.end_s] : [0, current.duration];
  }
  timeline.loop = player.loop;
  timeline.invalidate();
}

function resizeTimeline(): void {
  const canvas = $<HTMLCanvasElement>("timeline");
  const d = window.devicePixelRatio || 1;
  const w = canvas.parentElement!.clientWidth;
  canvas.style.height = `${timeline.cssHeight()}px`;
  canvas.width = Math.round(w * d);
  canvas.height = Math.round(timeline.cssHeight() * d);
  timeline.invalidate();
}

function resizeViews(): void {
  const c3 = $<HTMLCanvasElement>("robot");
  robot.resize(c3.clientWidth, c3.clientHeight);
  const cs = $<HTMLCanvasElement>("stick");
  const d = window.devicePixelRatio || 1;
  cs.width = Math.round(cs.clientWidth * d);
  cs.height = Math.round(cs.clientHeight * d);
  resizeTimeline();
  needDraw = true;
}

function cost(part: "robot" | "stick" | "timeline", since: number): void {
  const list = hooks.costs[part];
  list.push(performance.now() - since);
  if (list.length > 1000) list.splice(0, list.length - 1000);
}

let last = performance.now();
function frameLoop(now: number): void {
  const dt = Math.min(0.25, (now - last) / 1000);
  last = now;
  const wasPlaying = player.playing;
  const t = player.tick(dt);
  followAudio(t);
  if (wasPlaying !== player.playing) $("play").textContent = player.playing ? "❚❚ Pause" : "▶ Play";
  if (rendered) {
    const [f, frac] = framePosition(t, rendered.meta.fps, rendered.meta.frames);
    const changed = f !== shownFrame || needDraw;
    if (changed || player.playing) robot.setPose(rendered.bodies, f, frac); // between frames too, as the robot moves
    if (changed) {
      robot.highlight(activeMarks(rendered.meta.marks, t));
      const s0 = performance.now();
      stick.draw(rendered.keypoints, f, rendered.meta.keypoint_frame === "normalized", rendered.meta.keypoint_source);
      cost("stick", s0);
      shownFrame = f;
      hooks.frame = f;
    }
  }
  if (player.playing || needDraw || rendered === null || robot.controlsMoved) {
    const r0 = performance.now();
    robot.draw();
    cost("robot", r0);
    robot.controlsMoved = false;
    const t0 = performance.now();
    timeline.setTime(t);
    cost("timeline", t0);
    hooks.drawn++;
    hooks.frameTimes.push(now);
    if (hooks.frameTimes.length > 2000) hooks.frameTimes.splice(0, 1000);
    $("clock").textContent = `${t.toFixed(2)} s`;
  }
  needDraw = false;
  requestAnimationFrame(frameLoop);
}

function bind(): void {
  $("play").addEventListener("click", () => {
    player.toggle();
    $("play").textContent = player.playing ? "❚❚ Pause" : "▶ Play";
  });
  $("loop").addEventListener("change", updateLoop);
  $("half").addEventListener("change", () => {
    player.speed = $<HTMLInputElement>("half").checked ? 0.5 : 1;
  });
  $("front").addEventListener("click", () => {
    robot.view("front");
    needDraw = true;
  });
  $("side-view").addEventListener("click", () => {
    robot.view("side");
    needDraw = true;
  });
  $("undo").addEventListener("click", () => void change(api.undo()));
  $("redo").addEventListener("click", () => void change(api.redo()));
  $("traces").addEventListener("change", () => {
    timeline.expanded = $<HTMLInputElement>("traces").checked;
    resizeTimeline();
    timeline.draw();
  });
  const withSelected = (op: string, extra: Record<string, unknown> = {}) => () => {
    const o = selectedOrder();
    if (o === null) return say("select a section on the timeline first", true);
    void edit(op, { index: o, ...extra });
  };
  $("duplicate").addEventListener("click", withSelected("duplicate"));
  $("delete").addEventListener("click", withSelected("delete"));
  $("mirror").addEventListener("click", withSelected("mirror"));
  $("another").addEventListener("click", withSelected("reseed"));
  $("improvise").addEventListener("click", () => {
    const o = selectedOrder();
    const at = o === null ? editable(current?.sections ?? []).length : o + 1;
    const seed = $<HTMLInputElement>("seed").value.trim();
    const args: Record<string, unknown> = { at };
    if (seed !== "") args.seed = Number(seed);
    void edit("improvise", args).then(() => {
      timeline.selected = at;
      inspector();
      timeline.invalidate();
      timeline.draw();
    });
  });
  $("apply").addEventListener("click", () => {
    const o = selectedOrder();
    const s = current?.sections.find((x) => x.order === o);
    if (o === null || !s) return;
    const args: Record<string, unknown> = { index: o };
    const cycles = $<HTMLInputElement>("cycles").value.trim();
    const beats = Number($<HTMLInputElement>("beats").value);
    if (cycles !== "" && Number(cycles) * (current?.beats_per_cycle ?? 0) !== s.beats) args.cycles = Number(cycles);
    else if (beats !== s.beats) args.beats = beats;
    if (s.kind === "adavu") {
      const laya = Number($<HTMLSelectElement>("laya").value);
      const side = $<HTMLSelectElement>("side").value;
      if (laya !== s.laya) args.laya = laya;
      if (side !== s.side) args.side = side;
    }
    if (Object.keys(args).length === 1) return say("nothing changed");
    void edit("set", args);
  });
  $("save").addEventListener("click", async () => {
    try {
      const r = await api.save(null);
      showTimeline(r.timeline);
      say(`saved ${r.saved}`);
    } catch (e) {
      fail(e);
    }
  });
  $("export").addEventListener("click", async () => {
    const name = $<HTMLInputElement>("export-name").value.trim();
    try {
      const r = await api.export(name, false);
      say(`exported ${r.written}: ${r.summary}`);
    } catch (e) {
      if (e instanceof ApiError && e.status === 409) {
        if (confirm(`${e.message}\n\nExport anyway, marked as infeasible?`)) {
          try {
            const r = await api.export(name, true);
            say(`exported ${r.written} (NOT feasible: ${r.summary})`, true);
          } catch (e2) {
            fail(e2);
          }
        } else say("export cancelled: the dance is not feasible", true);
      } else fail(e);
    }
  });
  $<HTMLSelectElement>("files").addEventListener("change", (ev) => {
    const path = (ev.target as HTMLSelectElement).value;
    if (path) void openFile(path);
  });
  document.addEventListener("keydown", (e) => {
    if ((e.target as HTMLElement).tagName === "INPUT") return;
    if (e.key === " ") {
      e.preventDefault();
      $("play").click();
    } else if ((e.ctrlKey || e.metaKey) && e.key === "z") {
      e.preventDefault();
      $(e.shiftKey ? "redo" : "undo").click();
    }
  });
  new ResizeObserver(resizeViews).observe(document.querySelector("main") as HTMLElement);
}

let audio: HTMLAudioElement | null = null;
let audioRefused = false;

async function loadSong(): Promise<void> {
  audio?.pause();
  audio = null;
  try {
    timeline.song = await api.song();
  } catch {
    timeline.song = null;
  }
  if (timeline.song?.song) {
    audio = new Audio(`/api/song/audio?token=${encodeURIComponent(token)}`);
    audio.preload = "auto";
  }
  resizeTimeline();
}

/** The song follows the playhead (the player's clock leads; the audio is resynced when it drifts). */
function followAudio(t: number): void {
  if (!audio) return;
  if (!player.playing) {
    if (!audio.paused) audio.pause();
    audioRefused = false;
    return;
  }
  audio.playbackRate = player.speed;
  if (audio.paused) {
    if (audioRefused || t >= audio.duration) return;
    audio.currentTime = t;
    audio.play().catch(() => (audioRefused = true)); // a browser that blocks sound still plays the dance
  } else if (Math.abs(audio.currentTime - t) > 0.15) {
    audio.currentTime = t;
  }
}

async function openFile(path: string): Promise<void> {
  try {
    const t = await api.open(path);
    timeline.selected = null;
    player.seek(0);
    showTimeline(t);
    await loadSong();
    $<HTMLInputElement>("export-name").value = t.path.replace(/(\.score\.toml|\.chor\.json|\.npz)$/, "") + ".studio.chor.json";
    await rerender();
  } catch (e) {
    fail(e);
  }
}

async function main(): Promise<void> {
  timeline = new TimelineView($<HTMLCanvasElement>("timeline"), {
    seek: (t) => {
      player.seek(t);
      needDraw = true;
    },
    select: (o) => {
      timeline.selected = o;
      inspector();
      updateLoop();
    },
    move: (from, to) => void edit("move", { from, to }),
    trim: (order, beats) => void edit("set", { index: order, beats }),
  });
  try {
    const [state, d] = await Promise.all([api.state(), api.robot()]);
    desc = d;
    hooks.renderer = rendererName();
    hooks.quality = chooseQuality(params.get("quality"), hooks.renderer);
    robot = new RobotView($<HTMLCanvasElement>("robot"), desc, hooks.quality);
    if (hooks.quality === "low" && params.get("quality") !== "low") {
      $("robot").title = `software WebGL (${hooks.renderer}): drawn without antialiasing; ?quality=high for it`;
    }
    robot.controls.addEventListener("change", () => (robot.controlsMoved = true));
    stick = new StickView($<HTMLCanvasElement>("stick"));
    timeline.lower = desc.lower;
    timeline.upper = desc.upper;
    $("robot-name").textContent = `${state.robot} · ${state.folder}/`;
    const sel = $<HTMLSelectElement>("files");
    for (const f of state.files.filter((x) => x.kind !== "song")) {
      const o = document.createElement("option");
      o.value = f.path;
      o.textContent = `${f.path}`;
      sel.appendChild(o);
    }
    bind();
    resizeViews();
    requestAnimationFrame(frameLoop);
    if (state.timeline) {
      sel.value = state.timeline.path;
      showTimeline(state.timeline);
      await loadSong();
      $<HTMLInputElement>("export-name").value =
        state.timeline.path.replace(/(\.score\.toml|\.chor\.json|\.npz)$/, "") + ".studio.chor.json";
      await rerender();
    } else {
      say("open a score, a choreography or a pose file");
    }
    hooks.ready = true;
  } catch (e) {
    if (e instanceof ApiError && e.status === 403) say("this address lacks the studio's token: open the one it printed", true);
    else fail(e);
  }
}

void main();
