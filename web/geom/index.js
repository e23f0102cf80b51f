/* The geometry modules: vectors, the view transform, hit-testing, the preview solver. */
export * from './vec.js';
export * from './view.js';
export * from './hit.js';
export * from './solve.js';
export * from './shape.js';
