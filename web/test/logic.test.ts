import { describe, expect, it } from "vitest";
import {
  activeMarks,
  chooseQuality,
  dropOrder,
  frameAt,
  framePosition,
  isSoftwareRenderer,
  gridLines,
  keypointBounds,
  Player,
  sectionAt,
  timeToX,
  trimBeats,
  xToTime,
  type View,
} from "../src/logic";
import type { Mark, Section } from "../src/types";

function sec(order: number | undefined, a: number, b: number, startBeat = 0, beats = 1): Section {
  return {
    index: (order ?? -1) + 1,
    order,
    name: `s${order}`,
    kind: "adavu",
    adavu: "tatta",
    start_frame: a * 30,
    end_frame: b * 30,
    start_s: a,
    end_s: b,
    start_beat: startBeat,
    beats,
  };
}

describe("time <-> pixels", () => {
  const v: View = { x0: 10, width: 200, t0: 0, t1: 20 };
  it("round-trips inside the view and clamps outside", () => {
    for (const t of [0, 3.5, 10, 19.99]) expect(xToTime(timeToX(t, v), v)).toBeCloseTo(t, 9);
    expect(xToTime(-100, v)).toBe(0);
    expect(xToTime(1e6, v)).toBe(20);
    expect(timeToX(10, v)).toBe(110);
  });
  it("maps time to a frame inside the dance", () => {
    expect(frameAt(0, 30, 100)).toBe(0);
    expect(frameAt(1, 30, 100)).toBe(30);
    expect(frameAt(99, 30, 100)).toBe(99);
    expect(frameAt(-1, 30, 100)).toBe(0);
  });
});

describe("sections", () => {
  const secs = [sec(undefined, 0, 1), sec(0, 1, 3), sec(1, 3, 4), sec(2, 4, 8)];
  it("finds the section under a time", () => {
    expect(sectionAt(secs, 0.5)).toBe(0);
    expect(sectionAt(secs, 3.2)).toBe(2);
    expect(sectionAt(secs, 100)).toBe(3);
  });
  it("computes where a dragged block lands", () => {
    // drag s0 (1-3 s) past the middle of s2 (mid 6 s): it becomes last
    expect(dropOrder(secs, 0, 7)).toBe(2);
    // drag s2 to the start: first
    expect(dropOrder(secs, 2, 1.1)).toBe(0);
    // dropping on itself changes nothing
    expect(dropOrder(secs, 1, 3.4)).toBe(1);
    // between s0 and s1 (right half of s0): s2 goes to order 1
    expect(dropOrder(secs, 2, 2.5)).toBe(1);
  });
  it("trims to the nearest beat, at least one", () => {
    const bt = [0, 0.5, 1, 1.5, 2, 2.5];
    const s = sec(0, 0.5, 1.5, 1, 2);
    expect(trimBeats(s, 2.1, bt)).toBe(3);
    expect(trimBeats(s, 0.4, bt)).toBe(1);
    expect(trimBeats(s, 3.6, bt)).toBe(6); // beyond the grid: extrapolated at its period
  });
});

describe("the thala grid", () => {
  it("marks sam, anga boundaries and beats (adi: 4 + 2 + 2)", () => {
    const bt = Array.from({ length: 17 }, (_, i) => i * 0.75);
    const g = gridLines(bt, 8, [4, 2, 2]);
    expect(g.map((x) => x.level[0]).join("")).toBe("sbbbabab" + "sbbbabab" + "s");
    expect(g[8].t).toBeCloseTo(6);
  });
});

describe("marks", () => {
  const marks: Mark[] = [
    { kind: "limits", where: "j", start: 1, end: 1.0, frame: 30, bodies: [3], text: "" },
    { kind: "collision", where: "a / b", start: 0.9, end: 2, frame: 27, bodies: [3, 5], text: "" },
  ];
  it("lights the bodies of the violations at the playhead, collisions first", () => {
    expect([...activeMarks(marks, 0.5)]).toEqual([]);
    const at = activeMarks(marks, 1.05);
    expect(at.get(3)).toBe("collision");
    expect(at.get(5)).toBe("collision");
    expect([...activeMarks(marks.slice(0, 1), 1.1)]).toEqual([[3, "limits"]]); // shown a little longer
    expect([...activeMarks(marks.slice(0, 1), 1.2)]).toEqual([]);
  });
});

describe("the player", () => {
  it("plays, stops at the end, plays at half speed", () => {
    const p = new Player(10);
    p.tick(1);
    expect(p.t).toBe(0);
    p.toggle();
    p.tick(2);
    expect(p.t).toBe(2);
    p.speed = 0.5;
    p.tick(2);
    expect(p.t).toBe(3);
    p.tick(100);
    expect(p.t).toBe(10);
    expect(p.playing).toBe(false);
    p.toggle(); // from the end: starts again
    expect(p.t).toBe(0);
  });
  it("loops a region", () => {
    const p = new Player(10);
    p.loop = [2, 4];
    p.seek(3);
    p.toggle();
    p.tick(1.5);
    expect(p.t).toBeCloseTo(2.5);
    p.tick(5);
    expect(p.t).toBeCloseTo(3.5);
    expect(p.playing).toBe(true);
  });
});

describe("keypoint bounds", () => {
  it("ignores keypoints with no confidence", () => {
    const kp = new Float32Array([0, 0, 1, 2, 3, 1, 100, 100, 0]);
    expect(keypointBounds(kp)).toEqual([0, 0, 2, 3]);
    expect(keypointBounds(new Float32Array([5, 5, 0]))).toEqual([-1, -1, 1, 1]);
  });
});

describe("quality of the 3-D view", () => {
  it("is low on a software renderer unless asked, high on a GPU", () => {
    const swiftshader = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero) (0x0000C0DE)), SwiftShader driver)";
    expect(isSoftwareRenderer(swiftshader)).toBe(true);
    expect(isSoftwareRenderer("llvmpipe (LLVM 15.0.6, 256 bits)")).toBe(true);
    expect(isSoftwareRenderer("Microsoft Basic Render Driver")).toBe(true);
    expect(isSoftwareRenderer("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)")).toBe(false);
    expect(isSoftwareRenderer("Apple M2")).toBe(false);
    expect(chooseQuality(null, swiftshader)).toBe("low");
    expect(chooseQuality("high", swiftshader)).toBe("high");
    expect(chooseQuality(null, "Apple M2")).toBe("high");
    expect(chooseQuality("low", "Apple M2")).toBe("low");
    expect(chooseQuality("bogus", "Apple M2")).toBe("high");
  });
});

describe("framePosition", () => {
  it("agrees with frameAt and goes from 0 to 1 between two frames", () => {
    for (const t of [0, 0.01, 0.5, 1 / 30, 3.999, 4.0, 9.99]) {
      const [f, frac] = framePosition(t, 30, 300);
      expect(f).toBe(frameAt(t, 30, 300));
      expect(frac).toBeGreaterThanOrEqual(0);
      expect(frac).toBeLessThan(1);
      expect(f + frac).toBeCloseTo(Math.min(t * 30, 299), 6);
    }
  });
  it("holds the last frame and the first", () => {
    expect(framePosition(100, 30, 300)).toEqual([299, 0]);
    expect(framePosition(-1, 30, 300)).toEqual([0, 0]);
    expect(framePosition(0.5, 30, 1)).toEqual([0, 0]);
  });
});
