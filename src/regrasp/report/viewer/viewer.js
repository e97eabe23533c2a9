// The viewer page's controls (regrasp.report.viewer): the plan chooser and the step slider
// restyle the finger traces of the plotly scene with each step's positions.
(function () {
  var data = JSON.parse(document.getElementById('regrasp-data').textContent);
  var div = document.getElementById('viewer');
  var plan = document.getElementById('plan'), step = document.getElementById('step');
  var caption = document.getElementById('caption'), count = document.getElementById('count');
  var ix = data.index;
  var fixed = [ix.paths, ix.fingers, ix.land, ix.lift];
  function show() {
    var p = data.plans[+plan.value];
    if (!p) return;
    var s = p.steps[+step.value];
    var coarse = p.model === 'coarse';
    var groups = ix.mesh.concat(ix.contacts, ix.coarse);
    var vis = groups.map(function (i) { return (ix.coarse.indexOf(i) >= 0) === coarse; });
    Plotly.restyle(div, {visible: vis}, groups);
    var keys = ['paths', 'fingers', 'land', 'lift'];
    Plotly.restyle(div, {
      x: keys.map(function (k) { return s[k][0]; }),
      y: keys.map(function (k) { return s[k][1]; }),
      z: keys.map(function (k) { return s[k][2]; })}, fixed);
    caption.textContent = s.text;
    count.textContent = 'step ' + step.value + ' of ' + (p.steps.length - 1);
  }
  function choose() {
    var p = data.plans[+plan.value];
    step.max = p.steps.length - 1;
    step.value = 0;
    show();
  }
  plan.addEventListener('change', choose);
  step.addEventListener('input', show);
  document.getElementById('prev').addEventListener('click', function () {
    step.value = Math.max(0, +step.value - 1); show(); });
  document.getElementById('next').addEventListener('click', function () {
    step.value = Math.min(+step.max, +step.value + 1); show(); });
  if (data.plans.length) choose();
})();
