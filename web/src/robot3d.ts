// The robot in 3-D: meshes built once from the MJCF's geoms (sent by the server), placed at each
// frame from the body poses MuJoCo computed on the server. World axes are MuJoCo's (z up).
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import type { Quality } from "./logic";
import type { Geom, RobotDesc } from "./types";

/** The WebGL renderer this browser would use (e.g. "ANGLE (..., SwiftShader driver)"), "" if unknown. */
export function rendererName(): string {
  try {
    const gl = document.createElement("canvas").getContext("webgl2") ?? document.createElement("canvas").getContext("webgl");
    if (!gl) return "";
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    const name = String(info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));
    gl.getExtension("WEBGL_lose_context")?.loseContext();
    return name;
  } catch {
    return ""; // a probe only: never in the way of the page
  }
}

const MARK_COLOURS: Record<string, number> = {
  collision: 0xff1f1f,
  limits: 0xff8c00,
  speed: 0xffd000,
  accel: 0xffd000,
  torque: 0xff00aa,
};

function geometryOf(g: Geom, desc: RobotDesc): THREE.BufferGeometry {
  const [a, b, c] = g.size;
  switch (g.type) {
    case "box":
      return new THREE.BoxGeometry(2 * a, 2 * b, 2 * c);
    case "sphere":
      return new THREE.SphereGeometry(a, 24, 16);
    case "ellipsoid": {
      const s = new THREE.SphereGeometry(1, 24, 16);
      s.scale(a, b, c);
      return s;
    }
    case "capsule": {
      const s = new THREE.CapsuleGeometry(a, 2 * b, 8, 20);
      s.rotateX(Math.PI / 2); // three's capsules run along y, MuJoCo's along z
      return s;
    }
    case "cylinder": {
      const s = new THREE.CylinderGeometry(a, a, 2 * b, 24);
      s.rotateX(Math.PI / 2);
      return s;
    }
    case "mesh": {
      const m = desc.meshes[String(g.mesh)];
      const geo = new THREE.BufferGeometry();
      geo.setAttribute("position", new THREE.Float32BufferAttribute(m.vertices, 3));
      geo.setIndex(m.faces);
      geo.computeVertexNormals();
      return geo;
    }
    default:
      return new THREE.BoxGeometry(0.01, 0.01, 0.01);
  }
}

export class RobotView {
  readonly renderer: THREE.WebGLRenderer;
  readonly scene = new THREE.Scene();
  readonly camera: THREE.PerspectiveCamera;
  readonly controls: OrbitControls;
  /** The orbit controls moved the camera since the last draw. */
  controlsMoved = false;
  private bodies: THREE.Object3D[] = [];
  private materials = new Map<number, { mat: THREE.MeshLambertMaterial; colour: THREE.Color }[]>();
  private lit = new Map<number, string>();
  private target: THREE.Vector3;
  private tmpV = new THREE.Vector3();
  private tmpQ = new THREE.Quaternion();
  private distance: number;

  constructor(
    canvas: HTMLCanvasElement,
    private desc: RobotDesc,
    quality: Quality = "high",
  ) {
    const high = quality === "high";
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: high, preserveDrawingBuffer: true, powerPreference: "high-performance" });
    this.renderer.setPixelRatio(high ? Math.min(window.devicePixelRatio, 2) : 1);
    this.scene.background = new THREE.Color(0x1d2127);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.01, 50);
    this.camera.up.set(0, 0, 1);
    const cam = desc.camera;
    this.target = new THREE.Vector3(...(cam.target as [number, number, number]));
    const front = new THREE.Vector3(...(cam.front as [number, number, number]));
    this.distance = front.distanceTo(this.target);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.copy(this.target);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(2, -1, 3);
    this.scene.add(sun);
    const grid = new THREE.GridHelper(2, 20, 0x555555, 0x333333);
    grid.rotateX(Math.PI / 2);
    grid.position.z = this.floorZ();
    this.scene.add(grid);
    for (let b = 0; b < desc.bodies.length; b++) {
      const o = new THREE.Object3D();
      o.name = desc.bodies[b];
      this.bodies.push(o);
      this.scene.add(o);
    }
    for (const g of desc.geoms) {
      const colour = new THREE.Color(g.rgba[0], g.rgba[1], g.rgba[2]);
      const mat = new THREE.MeshLambertMaterial({
        color: colour.clone(),
        transparent: g.rgba[3] < 1,
        opacity: g.rgba[3],
      });
      const mesh = new THREE.Mesh(geometryOf(g, desc), mat);
      mesh.position.set(g.pos[0], g.pos[1], g.pos[2]);
      mesh.quaternion.set(g.quat[1], g.quat[2], g.quat[3], g.quat[0]);
      this.bodies[g.body].add(mesh);
      const list = this.materials.get(g.body) ?? [];
      list.push({ mat, colour });
      this.materials.set(g.body, list);
    }
    this.setPose(new Float32Array(desc.home), 0);
    this.view("front");
  }

  private floorZ(): number {
    let z = Infinity;
    for (let b = 1; b < this.desc.bodies.length; b++) z = Math.min(z, this.desc.home[b * 7 + 2]);
    return Number.isFinite(z) ? z - 0.05 : 0;
  }

  /** Front or side view (the robot's own facing, from the server's front camera). */
  view(which: "front" | "side"): void {
    const f = this.desc.camera.facing;
    const facing = new THREE.Vector3(f[0], f[1], f[2]).normalize();
    const dir = which === "front" ? facing : new THREE.Vector3(0, 0, 1).cross(facing).normalize();
    this.camera.position.copy(this.target).addScaledVector(dir, this.distance);
    this.controls.target.copy(this.target);
    this.controls.update();
  }

  resize(width: number, height: number): void {
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / Math.max(1, height);
    this.camera.updateProjectionMatrix();
  }

  /** Place every body from frame `frame` of `poses` ((T, nbody, 7) flattened), or `frac` of the
   * way to the next frame (positions lerped, orientations slerped). */
  setPose(poses: Float32Array, frame: number, frac = 0): void {
    const n = this.bodies.length;
    const o = frame * n * 7;
    if (o + n * 7 > poses.length) return;
    const next = frac > 0 && o + 2 * n * 7 <= poses.length;
    for (let b = 0; b < n; b++) {
      const i = o + b * 7;
      const body = this.bodies[b];
      body.position.set(poses[i], poses[i + 1], poses[i + 2]);
      body.quaternion.set(poses[i + 4], poses[i + 5], poses[i + 6], poses[i + 3]);
      if (next) {
        const j = i + n * 7;
        body.position.lerp(this.tmpV.set(poses[j], poses[j + 1], poses[j + 2]), frac);
        body.quaternion.slerp(this.tmpQ.set(poses[j + 4], poses[j + 5], poses[j + 6], poses[j + 3]), frac);
      }
    }
  }

  /** Colour the bodies with a violation now (body -> kind); every other body its own colour. */
  highlight(active: Map<number, string>): void {
    for (const [body, kind] of this.lit) {
      if (active.get(body) === kind) continue;
      for (const m of this.materials.get(body) ?? []) {
        m.mat.color.copy(m.colour);
        m.mat.emissive.setHex(0);
      }
      this.lit.delete(body);
    }
    for (const [body, kind] of active) {
      if (this.lit.get(body) === kind) continue;
      const hex = MARK_COLOURS[kind] ?? 0xff0000;
      for (const m of this.materials.get(body) ?? []) {
        m.mat.color.setHex(hex);
        m.mat.emissive.setHex(hex).multiplyScalar(0.35);
      }
      this.lit.set(body, kind);
    }
  }

  draw(): void {
    this.renderer.render(this.scene, this.camera);
  }
}
