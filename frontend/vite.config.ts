import { defineConfig } from 'vitest/config';
import react from '@vitejs/plugin-react';

// Backend used by `npm run dev`; override with REHAB_API=http://host:port.
const apiTarget = process.env.REHAB_API ?? 'http://127.0.0.1:8000';

export default defineConfig({
  plugins: [react()],
  server: {
    proxy: {
      '/api': { target: apiTarget, ws: true, changeOrigin: true },
    },
  },
  build: {
    outDir: 'dist',
    emptyOutDir: true,
  },
  test: {
    include: ['src/**/*.test.ts'],
    environment: 'node',
  },
});
