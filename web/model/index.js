/* The model modules: assembly documents, motions, candidates, the step history. */
export * from './assembly.js';
export * from './motion.js';
export * from './candidate.js';
export * from './history.js';
export * from './auxiliary.js';
export * from './bvh.js';
