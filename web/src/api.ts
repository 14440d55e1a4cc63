// The studio's API, with the run's token on every call.
import type { Rendered, RenderMeta, RobotDesc, Song, Timeline } from "./types";

export class ApiError extends Error {
  constructor(
    message: string,
    public status: number,
  ) {
    super(message);
  }
}

export class Api {
  constructor(private token: string) {}

  private async call<T>(method: string, path: string, body?: unknown): Promise<T> {
    const res = await fetch(path, {
      method,
      headers: { "X-Studio-Token": this.token, "Content-Type": "application/json" },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
    const data = (await res.json()) as T & { error?: string };
    if (!res.ok) throw new ApiError(data.error ?? `HTTP ${res.status}`, res.status);
    return data;
  }

  state(): Promise<{ folder: string; robot: string; files: { path: string; kind: string }[]; timeline: Timeline | null }> {
    return this.call("GET", "/api/state");
  }
  robot(): Promise<RobotDesc> {
    return this.call("GET", "/api/robot");
  }
  open(path: string): Promise<Timeline> {
    return this.call("POST", "/api/open", { path });
  }
  edit(op: string, args: Record<string, unknown>): Promise<Timeline> {
    return this.call("POST", "/api/edit", { op, args });
  }
  undo(): Promise<Timeline> {
    return this.call("POST", "/api/undo", {});
  }
  redo(): Promise<Timeline> {
    return this.call("POST", "/api/redo", {});
  }
  song(): Promise<Song> {
    return this.call("GET", "/api/song");
  }
  save(path: string | null): Promise<{ saved: string; timeline: Timeline }> {
    return this.call("POST", "/api/save", { path });
  }
  export(path: string, force: boolean): Promise<{ written: string; feasible: boolean; summary: string }> {
    return this.call("POST", "/api/export", { path, force });
  }

  private async bin(key: string, name: string): Promise<Float32Array> {
    const res = await fetch(`/api/render/${key}/${name}.bin`, { headers: { "X-Studio-Token": this.token } });
    if (!res.ok) throw new ApiError(`${name}: HTTP ${res.status}`, res.status);
    return new Float32Array(await res.arrayBuffer());
  }

  async render(): Promise<Rendered> {
    const meta = await this.call<RenderMeta>("GET", "/api/render");
    const [bodies, keypoints, joints] = await Promise.all([
      this.bin(meta.key, "bodies"),
      this.bin(meta.key, "keypoints"),
      this.bin(meta.key, "joints"),
    ]);
    return { meta, bodies, keypoints, joints };
  }
}
