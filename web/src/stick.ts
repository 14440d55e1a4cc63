// The dancer's stick figure (2-D keypoints, COCO-18), in a fixed frame fitted to the whole dance.
import { keypointBounds } from "./logic";

// COCO-18: the right side (r_shoulder, r_elbow, r_wrist, r_hip, r_knee, r_ankle, r_eye, r_ear), the left.
const RIGHT = new Set([2, 3, 4, 8, 9, 10, 14, 16]);
const LEFT = new Set([5, 6, 7, 11, 12, 13, 15, 17]);

export class StickView {
  private bounds: [number, number, number, number] = [-1, -1, 1, 1];
  private ctx: CanvasRenderingContext2D;
  /** The skeleton's bones (keypoint index pairs; the server sends robodance's). */
  bones: [number, number][] = [];

  constructor(private canvas: HTMLCanvasElement) {
    this.ctx = canvas.getContext("2d") as CanvasRenderingContext2D;
  }

  fit(kp: Float32Array): void {
    this.bounds = keypointBounds(kp);
  }

  draw(kp: Float32Array, frame: number, yUp: boolean, label: string): void {
    const c = this.ctx;
    const w = this.canvas.width, h = this.canvas.height;
    c.fillStyle = "#15181d";
    c.fillRect(0, 0, w, h);
    c.fillStyle = "#8b949e";
    c.font = `${Math.round(11 * (window.devicePixelRatio || 1))}px sans-serif`;
    c.fillText(label, 8, 16 * (window.devicePixelRatio || 1));
    const [x0, y0, x1, y1] = this.bounds;
    const pad = 0.1;
    const sx = (w * (1 - 2 * pad)) / Math.max(1e-6, x1 - x0);
    const sy = (h * (1 - 2 * pad)) / Math.max(1e-6, y1 - y0);
    const s = Math.min(sx, sy);
    const cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    const px = (x: number) => w / 2 + (x - cx) * s;
    const py = (y: number) => (yUp ? h / 2 - (y - cy) * s : h / 2 + (y - cy) * s);
    const o = frame * 18 * 3;
    if (o + 54 > kp.length) return;
    c.lineWidth = 3 * (window.devicePixelRatio || 1);
    c.lineCap = "round";
    for (const [a, b] of this.bones) {
      if (kp[o + a * 3 + 2] <= 0 || kp[o + b * 3 + 2] <= 0) continue;
      c.strokeStyle = RIGHT.has(b) ? "#f0883e" : LEFT.has(b) ? "#58a6ff" : "#e6edf3";
      c.beginPath();
      c.moveTo(px(kp[o + a * 3]), py(kp[o + a * 3 + 1]));
      c.lineTo(px(kp[o + b * 3]), py(kp[o + b * 3 + 1]));
      c.stroke();
    }
    c.fillStyle = "#e6edf3";
    for (let k = 0; k < 18; k++) {
      if (kp[o + k * 3 + 2] <= 0) continue;
      c.beginPath();
      c.arc(px(kp[o + k * 3]), py(kp[o + k * 3 + 1]), 2.5 * (window.devicePixelRatio || 1), 0, 2 * Math.PI);
      c.fill();
    }
  }
}
