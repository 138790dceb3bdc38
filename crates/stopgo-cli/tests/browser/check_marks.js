// Evaluated in the viewer page by tests/browser.rs: reads the marks, the
// readout at two moments, the ticks, and clicks and zooms on the AV.
(async function () {
  const out = {};
  const V = window.stopgoViewer;
  const $ = (id) => document.getElementById(id);
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  out.trace_marks = V.marks();
  out.av_note = $("avnote").textContent;
  out.slider_interval_marks = V.sliderMarks().filter((m) => m.kind === "interval").length;
  out.events = V.marks().filter((m) => m.kind === "event").map((m) => ({ t: m.t, label: m.label }));
  const onset = V.marks().find((m) => m.kind === "onset");
  out.onset_mark_t = onset ? onset.t : null;
  // Purple (the interval colour, #8232aa) in the trace's column of each interval start after the first.
  const trace = $("trace"), g = trace.getContext("2d");
  const ivs = V.marks().filter((m) => m.kind === "interval");
  out.purple_columns = ivs.filter((m) => m.t > ivs[0].t + 1e-9).map((m) => {
    const x = Math.round(m.x);
    const px = g.getImageData(x - 1, 30, 3, trace.height - 80).data;
    for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - 130) < 25 && px[i + 1] < 90 && Math.abs(px[i + 2] - 170) < 25) return true;
    return false;
  });
  V.seek(100);
  out.readout_100 = V.readout();
  V.seek(200);
  out.readout_200 = V.readout();
  out.ticks = V.ticks();
  out.av_color = V.avColor();
  out.layout = V.layout();
  // Click on the AV: mouse down and up on its car.
  const ring = $("ring");
  out.av_id = V.ids()[V.isAv().indexOf(true)];
  const click = (xy) => {
    const r = ring.getBoundingClientRect();
    const opt = { clientX: r.left + xy[0] * r.width / ring.width, clientY: r.top + xy[1] * r.height / ring.height, bubbles: true };
    ring.dispatchEvent(new MouseEvent("mousedown", opt));
    ring.dispatchEvent(new MouseEvent("mouseup", opt));
  };
  click(V.carCanvasXY(out.av_id));
  await sleep(50);
  out.picked = $("picked").textContent;
  // Zoom in three wheel steps about the AV: it stays under the pointer.
  const xy = V.carCanvasXY(out.av_id);
  const r = ring.getBoundingClientRect();
  for (let k = 0; k < 3; k++) {
    ring.dispatchEvent(new WheelEvent("wheel", { deltaY: -100, clientX: r.left + xy[0] * r.width / ring.width, clientY: r.top + xy[1] * r.height / ring.height, bubbles: true, cancelable: true }));
  }
  out.zoom = V.zoom().zoom;
  out.picked_after_zoom = V.carAt(xy[0], xy[1]);
  return out;
})()
