/* The drawing modules; every function takes the canvas context. */
export * from './style.js';
export * from './links.js';
export * from './markers.js';
export * from './overlay.js';
export * from './grid.js';
export * from './plot.js';
export * from './scene.js';
export * from './bvh.js';
