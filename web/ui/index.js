/* The interface modules. */
export * from './dom.js';
export * from './format.js';
export * from './errors.js';
export * from './notify.js';
export * from './router.js';
export * from './canvas.js';
export * from './gallery.js';
export * from './historyview.js';
export * from './timeline.js';
export * from './jobwatch.js';
export * from './optimize.js';
export * from './auth.js';
export * from './teams.js';
export * from './project.js';
export * from './editor.js';
export * from './jobs.js';
