/*
 * Numbers as a designer reads them: marker errors (FORMAT.md, a fraction of the
 * character's size) as percentages, sigma_min with three significant digits, times and
 * lengths.
 */

/* A marker error (a fraction of the characteristic length) as "4.6%". */
export function percent(x) {
    if (!Number.isFinite(x)) return '–';
    const p = x * 100;
    return `${p >= 10 ? p.toFixed(0) : p >= 1 ? p.toFixed(1) : p.toFixed(2)}%`;
}

/* sigma_min as "0.0161" (`digits` significant digits). */
export function sigma(x, digits = 3) {
    if (!Number.isFinite(x)) return '–';
    return x >= 0.001 ? (+x.toPrecision(digits)).toString() : x.toExponential(1);
}

/* A number with `digits` significant digits. */
export function num(x, digits = 4) {
    if (!Number.isFinite(x)) return '–';
    return Math.abs(x) >= 1e5 || (x !== 0 && Math.abs(x) < 1e-3) ? x.toExponential(2)
        : (+x.toPrecision(digits)).toString();
}

/* An ISO time as a short local date and time. */
export function when(iso) {
    if (!iso) return '';
    const d = new Date(iso);
    if (Number.isNaN(d.getTime())) return String(iso);
    return d.toLocaleString(undefined, { month: 'short', day: 'numeric', hour: '2-digit',
        minute: '2-digit' });
}

/* The next 22:00 local time as an ISO 8601 string (for "run tonight"). */
export function tonight(now = new Date()) {
    const t = new Date(now);
    t.setHours(22, 0, 0, 0);
    if (t <= now) t.setDate(t.getDate() + 1);
    return t.toISOString().replace(/\.\d{3}Z$/, 'Z');
}
