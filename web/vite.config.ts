/// <reference types="vitest/config" />
// Builds the page into the Python package (robodance/studio/static), where the server and the
// wheel find it; `make web` runs it. Vitest's unit tests are in test/.
import { defineConfig } from "vite";

export default defineConfig({
  base: "/",
  build: {
    outDir: "../robodance/studio/static",
    emptyOutDir: true,
    chunkSizeWarningLimit: 1024,
  },
  test: {
    include: ["test/**/*.test.ts"],
    environment: "node",
  },
});
