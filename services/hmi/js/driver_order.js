// The driver world's draw order (three.js renderOrder; a group's order places its meshes before
// their own does), nearest first: what a nearer thing covers fails the depth test unshaded
// (software WebGL shades on the CPU and tests depth first; window.driver.frameFragments() counts it).
export const DRAW_ORDER = Object.freeze({
  cockpit: -2, // the ego's own body, nearest of all
  vehicles: -1, // before the road they stand on
  roadside: 0, // rails, posts, trees, signs (three.js's default)
  marks: 1, // before the asphalt: their depth offset wins the test
  asphalt: 2,
  grass: 3, // only the pixels nothing else covers
  hud: 10, // the head-up image over everything, the vehicles' shadows too
});
