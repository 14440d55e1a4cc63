// What the studio's API sends (robodance/studio/*.py): kept in one place for the page.

export interface Section {
  index: number;
  order?: number;
  name: string;
  kind: string;
  adavu: string | null;
  start_beat?: number;
  end_beat?: number;
  beats?: number;
  start_frame: number;
  end_frame: number;
  start_s: number;
  end_s: number;
  laya?: number;
  side?: string;
  variant?: number;
  mirror?: boolean;
  amplitude?: number;
  seed?: number;
  end?: string | null;
  at?: string;
  info?: Record<string, unknown>;
}

export interface Timeline {
  kind: string;
  path: string;
  title: string;
  thala: string | null;
  beats_per_cycle: number;
  angas: number[];
  tempo: number | null;
  fps: number;
  frames: number;
  duration: number;
  beats: number;
  beat_times: number[];
  sections: Section[];
  revision: number;
  can_undo: boolean;
  can_redo: boolean;
  dirty: boolean;
  editable: boolean;
  song: string | null;
  message?: string;
}

export interface Mark {
  kind: string;
  where: string;
  start: number;
  end: number;
  frame: number;
  bodies: number[];
  text: string;
}

export interface RenderMeta {
  key: string;
  fps: number;
  frames: number;
  duration: number;
  robot: string;
  joints: string[];
  arrays: Record<string, number[]>;
  keypoint_frame: string;
  keypoint_source: string;
  feasible: boolean;
  summary: string;
  marks: Mark[];
  bones: [number, number][];
}

export interface Geom {
  id: number;
  name: string;
  type: string;
  body: number;
  size: number[];
  pos: number[];
  quat: number[];
  rgba: number[];
  mesh?: number;
}

export interface RobotDesc {
  robot: string;
  bodies: string[];
  geoms: Geom[];
  meshes: Record<string, { vertices: number[]; faces: number[] }>;
  joints: string[];
  lower: number[];
  upper: number[];
  camera: { front: number[]; facing: number[]; up: number[]; target: number[] };
  home: number[];
}

export interface Song {
  song: string | null;
  duration?: number;
  min?: number[];
  max?: number[];
}

export interface Rendered {
  meta: RenderMeta;
  bodies: Float32Array;
  keypoints: Float32Array;
  joints: Float32Array;
}
