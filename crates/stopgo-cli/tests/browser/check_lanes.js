// The lanes of a page of several lanes side by side: at time T (the caller sets
// window.stopgoLanesAt before), the vehicles drawn per lane, the lane changes so far,
// the cars' distances from the ring's centre (a ring) and the road's marks.
(function () {
  const v = window.stopgoViewer;
  const at = window.stopgoLanesAt;
  if (v.road().kind === "open") v.setWindow(at.window_m);
  v.seek(at.t_s);
  const radii = [];
  if (v.road().kind === "ring") {
    for (const id of v.ids()) {
      const [x, y] = v.carCanvasXY(id);
      if (isFinite(x) && isFinite(y)) radii.push(Math.hypot(x - 300, y - 300));
    }
  }
  return {
    lanes: v.lanes(),
    drawn: v.drawn(),
    radii: radii,
    marks: v.roadMarks(),
    stats: document.getElementById("stats").textContent,
  };
})()
