// The service's page (api/web.py): a client of the /v1 API. three.js, its GLTFLoader and
// OrbitControls come from the bundle the service serves from the nicegui package's files.
import { GLTFLoader, OrbitControls, THREE } from "/static/three/index.js";

// the plan options the page offers are every property of PlanOptionsModel in /openapi.json,
// in its order, with their types, defaults, bounds and help: no list of them is kept here
const OPTIONS_MODEL = "PlanOptionsModel";
const MAX_GRID = 12; // planner.render.picture.MAX_GRID_PANELS: render.png?grid=K draws K <= 12
const POLL_MS = 400;
const JOBS_MS = 5000;
const $ = (id) => document.getElementById(id);

const state = { record: null, rank: 0, samples: {}, tasks: {} };
window.graspPage = state; // for a look from the browser's console (and the tests)
state.running = null; // the URL of the plan being followed (202), for Cancel

class Problem extends Error {}

// ------------------------------------------------------------------------------------------
// the API
// ------------------------------------------------------------------------------------------

// the server's API key (GRASP_PLANNER_API_KEY), when it has one: kept for this tab only
const KEY = "grasp-planner-api-key";

function headers(extra = {}) {
  const key = sessionStorage.getItem(KEY);
  return key ? { ...extra, "X-API-Key": key } : extra;
}

async function call(url, init = {}) {
  const response = await fetch(url, { ...init, headers: headers(init.headers) });
  const text = await response.text();
  const data = text ? JSON.parse(text) : null;
  if (!response.ok) {
    const detail = data && data.detail ? data.detail : `${response.status} ${response.statusText}`;
    throw new Problem(typeof detail === "string" ? detail : JSON.stringify(detail));
  }
  return { status: response.status, data, location: response.headers.get("Location") };
}

const postJson = (url, body) => call(url, {
  method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
});

function showError(error) {
  $("error").textContent = error instanceof Problem ? error.message : String(error);
  $("status").textContent = "";
}

function clearMessages() {
  $("error").textContent = "";
  $("status").textContent = "";
}

// ------------------------------------------------------------------------------------------
// the choices: meshes, hands, tasks, options
// ------------------------------------------------------------------------------------------

function fill(select, entries) {
  select.replaceChildren(...entries.map(([value, label]) => new Option(label, value)));
}

async function loadMeshes() {
  const { data } = await call("/v1/meshes");
  data.samples.forEach((s) => { state.samples[s.id] = s.description; });
  fill($("mesh"), data.samples.map((s) => [s.id, s.id]));
  $("mesh").value = data.samples.some((s) => s.id === "sample:mug") ? "sample:mug" : $("mesh").value;
  describeMesh();
}

function describeMesh() {
  $("mesh-description").textContent = state.samples[$("mesh").value] || "";
}

async function loadHands() {
  const { data } = await call("/v1/hands");
  fill($("hand"), data.hands.map((h) => [h.id, `${h.name} (${h.dof} dof)`]));
  if (data.hands.some((h) => h.id === "three-finger")) $("hand").value = "three-finger";
}

async function loadTasks() {
  const { data } = await call("/v1/tasks");
  data.tasks.forEach((t) => { state.tasks[t.id] = t; });
  fill($("task"), [["", "(none: the classic measures)"],
    ...data.tasks.map((t) => [t.id, `${t.id}: ${t.title}`])]);
  if (state.tasks.lift_and_place) $("task").value = "lift_and_place";
  describeTask();
}

function describeTask() {
  const task = state.tasks[$("task").value];
  $("task-description").textContent = task ? (task.entry.description || task.title) : "";
  $("task-ellipsoids").replaceChildren(...(task ? ellipsoidsInWords(task.entry) : []));
}

const COMPONENTS = {
  3: { wrench: ["f_x", "f_y", "m_z"], twist: ["v_x", "v_y", "w_z"] },
  6: { wrench: ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z"],
    twist: ["v_x", "v_y", "v_z", "w_x", "w_y", "w_z"] },
};
const FRAME_WORDS = {
  mesh_at_com: "the mesh file's axes at the object's centre of mass",
  principal_axes: "the object's principal axes of inertia at its centre of mass (the body frame O)",
};

const listed = (names, values, unit) => names.map((n, i) => `${n} ${fmt(values[i])} ${unit(n)}`)
  .join(", ");
const forceUnit = (n) => (n.startsWith("f") ? "N" : "N m");
const twistUnit = (n) => (n.startsWith("v") ? "m/s" : "rad/s");

// a task entry (tasks_library schema) in words: one line per ellipsoid, the frame, gamma
function ellipsoidsInWords(entry) {
  const d = entry.dimension || 6;
  const names = COMPONENTS[d];
  const wrench = entry.wrench;
  const centre = wrench.center || new Array(d).fill(0);
  const gravity = wrench.gravity;
  const weight = gravity
    ? `, plus the weight: m × ${fmt(gravity.acceleration ?? 9.81)} m/s² against gravity along ` +
      `(${gravity.direction.map(fmt).join(", ")}) (normalised) in the force rows`
    : "";
  const centred = centre.every((c) => c === 0) ? "0" : `(${centre.map(fmt).join(", ")})`;
  const gamma = entry.gamma;
  const lines = [
    `Wrench ellipsoid A, the wrenches the grasp must be able to apply to the object: ` +
      `semi-axes ${listed(names.wrench, wrench.radii, forceUnit)}; centre c = ${centred}${weight}.`,
    `Twist ellipsoid B, the object motions the hand must be able to produce: ` +
      `semi-axes ${listed(names.twist, entry.twist.radii, twistUnit)}; centred at 0.`,
    `Both in the task frame, ${FRAME_WORDS[entry.frame || "mesh_at_com"] || entry.frame}` +
      (entry.axes ? `: ${entry.axes}` : "."),
    `γ = ${fmt(gamma)}: PM = γ μ_t + (1 − γ) μ_w weighs ` +
      (gamma > 0.5 ? "motion (the twist ellipsoid) more" : gamma < 0.5
        ? "stability (the wrench ellipsoid) more" : "both alike") + ".",
  ];
  return lines.map((text) => Object.assign(document.createElement("p"), { textContent: text }));
}

// one field of the schema: {kind: enum|boolean|number|integer|string, nullable, enum,
// examples, min, max}
function fieldOf(property) {
  const choices = property.anyOf || [property];
  const main = choices.find((c) => c.type !== "null");
  return {
    kind: main.enum ? "enum" : main.type,
    nullable: choices.some((c) => c.type === "null"),
    enum: main.enum,
    examples: property.examples || main.examples || [],
    min: main.minimum ?? main.exclusiveMinimum,
    max: main.maximum ?? main.exclusiveMaximum,
    value: property.default,
    description: property.description || "",
  };
}

function inputOf(name, field) {
  if (field.kind === "enum") {
    const select = document.createElement("select");
    const entries = field.enum.map((v) => [v, v]);
    fill(select, field.nullable ? [["", "(default)"], ...entries] : entries);
    select.value = field.value ?? "";
    return select;
  }
  const input = document.createElement("input");
  if (field.kind === "boolean") {
    input.type = "checkbox";
    input.checked = Boolean(field.value);
    return input;
  }
  if (field.kind === "string") {
    // free text (verify's tiers, fingers' names), with the schema's examples offered
    input.type = "text";
    input.value = field.value ?? "";
    input.placeholder = field.nullable ? "default" : "";
    input.examples = document.createElement("datalist");
    input.examples.id = `examples-${name}`;
    fill(input.examples, field.examples.map((v) => [v, v]));
    input.setAttribute("list", input.examples.id);
    return input;
  }
  input.type = "number";
  input.step = field.kind === "integer" ? "1" : "any";
  if (field.min !== undefined) input.min = field.min;
  if (field.max !== undefined) input.max = field.max;
  input.value = field.value ?? "";
  input.placeholder = field.nullable ? "default" : "";
  return input;
}

async function loadOptions() {
  const { data } = await call("/openapi.json");
  const properties = data.components.schemas[OPTIONS_MODEL].properties;
  state.fields = {};
  const rows = Object.keys(properties).map((name) => {
    const field = fieldOf(properties[name]);
    const input = inputOf(name, field);
    input.id = `option-${name}`;
    state.fields[name] = field;
    const label = document.createElement("label");
    label.title = field.description; // the option's help, as the CLI's --help gives it
    label.append(name, input, ...(input.examples ? [input.examples] : []));
    return label;
  });
  $("options").replaceChildren(...rows);
}

function options() {
  const out = {};
  for (const [name, field] of Object.entries(state.fields)) {
    const input = $(`option-${name}`);
    if (field.kind === "boolean") out[name] = input.checked;
    else if (input.value === "") continue; // the API's default
    else if (field.kind === "enum" || field.kind === "string") out[name] = input.value;
    else out[name] = field.kind === "integer" ? parseInt(input.value, 10) : Number(input.value);
  }
  return out;
}

// ------------------------------------------------------------------------------------------
// upload, plan, progress
// ------------------------------------------------------------------------------------------

async function upload(event) {
  event.preventDefault();
  clearMessages();
  const file = $("mesh-file").files[0];
  if (!file) return showError("choose a mesh file first");
  const form = new FormData();
  form.append("file", file, file.name);
  form.append("scale", $("unit").value);
  try {
    const { data } = await call("/v1/meshes", { method: "POST", body: form });
    const label = `${file.name} (${$("unit").selectedOptions[0].text})`;
    $("mesh").add(new Option(label, data.id));
    $("mesh").value = data.id;
    state.samples[data.id] = `uploaded ${file.name}, id ${data.id.slice(0, 12)}`;
    describeMesh();
    $("status").textContent = `uploaded ${file.name}`;
  } catch (error) {
    showError(error);
  }
}

function planRequest() {
  const task = $("task").value;
  return { mesh: $("mesh").value, hand: $("hand").value, task: task || null, options: options() };
}

function progressText(view) {
  const p = view.progress;
  if (p === null || p === undefined) return view.status;
  if (typeof p !== "object") return `${view.status}: ${p}`;
  const count = p.total ? ` ${p.done ?? 0}/${p.total}` : "";
  return `${view.status}: ${p.stage ?? ""}${count}`;
}

// a failed plan's error: a problem (its detail) or a text
const errorText = (error) => (error && typeof error === "object" ? error.detail : error);

const sleep = (ms) => new Promise((resolve) => { setTimeout(resolve, ms); });

class Cancelled extends Error {}

// a 202's plan: poll until it is done (its record), failed (its error) or cancelled
async function follow(url) {
  for (;;) {
    const { data } = await call(url);
    if (data.status === "failed") throw new Problem(errorText(data.error) || "the plan failed");
    if (data.status === "cancelled") throw new Cancelled(`cancelled (${progressText(data)})`);
    if (data.status === "done" || (data.status === undefined && "top" in data)) {
      return "top" in data ? data : (await call(url)).data;
    }
    $("status").textContent = progressText(data);
    await sleep(POLL_MS);
  }
}

async function startPlan() {
  clearMessages();
  $("plan-button").disabled = true;
  $("status").textContent = "planning...";
  try {
    const answer = await postJson("/v1/plans", planRequest());
    let record = answer.data;
    if (answer.status === 202) {
      state.running = answer.location || `/v1/plans/${answer.data.id}`;
      $("cancel-button").hidden = false;
      $("cancel-button").disabled = false;
      record = await follow(state.running);
    }
    await show(record);
  } catch (error) {
    if (error instanceof Cancelled) $("status").textContent = error.message;
    else showError(error);
  } finally {
    state.running = null;
    $("cancel-button").hidden = true;
    $("plan-button").disabled = false;
  }
}

// DELETE /v1/plans/{id}: the plan stops at its next progress report; follow() sees it
async function cancelPlan() {
  if (!state.running) return;
  $("cancel-button").disabled = true;
  try {
    await call(state.running, { method: "DELETE" });
    $("status").textContent = "cancelling...";
  } catch (error) {
    showError(error); // 409: it finished meanwhile, and follow() shows it
  }
}

// ------------------------------------------------------------------------------------------
// the result: grasps, measures, verdict, downloads
// ------------------------------------------------------------------------------------------

const fmt = (v) => (typeof v === "number" ? Number(v.toPrecision(4)).toString() : String(v));

function table(element, header, rows) {
  const tr = (cells, tag) => {
    const row = document.createElement("tr");
    cells.forEach((c) => {
      const cell = document.createElement(tag);
      if (c && typeof c === "object") { cell.textContent = c.text; cell.className = c.cls; }
      else cell.textContent = c === null || c === undefined ? "" : fmt(c);
      row.append(cell);
    });
    return row;
  };
  element.replaceChildren(tr(header, "th"), ...rows.map((r) => tr(r, "td")));
}

function showMeasures(grasp) {
  const taking = grasp.taking || {};
  const rows = [["PM", grasp.pm], ["stage", grasp.stage],
    ...Object.entries(grasp.measures || {}),
    ["holdable", taking.holdable], ["not holdable because", taking.not_holdable_because],
    ["collision free", taking.collision_free], ["within effort", taking.within_effort]];
  table($("measures"), ["measure", "value"], rows.filter(([, v]) => v !== undefined));
}

function showVerdict(record, grasp) {
  const summary = record.verification;
  const verification = (grasp.taking || {}).verification;
  $("verification").textContent = summary
    ? `protocol ${summary.protocol}: ${summary.held} of ${summary.tried} tried held; ` +
      `the first grasp is rank ${summary.chosen_rank}` +
      (verification ? `; this grasp ${verification.success ? "holds" : "slips"}` : "")
    : "not verified (choose verify in the options)";
  const directions = verification ? verification.directions || [] : [];
  table($("verdict"), ["direction", "held", "translation (m)", "rotation (deg)", "failed at"],
    directions.map((d) => [d.direction,
      { text: d.held ? "held" : "slipped", cls: d.held ? "held" : "slipped" },
      d.translation, d.rotation, d.failed_at]));
}

function sceneUrl() {
  const id = state.record.id;
  return `/v1/plans/${id}/scene.glb?frame=${$("frame").value}&rank=${state.rank}`;
}

function showDownloads() {
  const id = state.record.id;
  const links = [[`/v1/plans/${id}`, `plan-${id}.json`, "result JSON"],
    [sceneUrl(), `grasp-${id}-${state.rank}.glb`, "scene GLB"],
    [`/v1/plans/${id}/render.png?rank=${state.rank}`, `grasp-${id}-${state.rank}.png`, "picture PNG"]];
  const k = Math.min(state.record.top.length, MAX_GRID);
  if (k > 1) {
    links.push([`/v1/plans/${id}/render.png?grid=${k}`, `grasps-${id}-top${k}.png`,
      `top-${k} grid PNG`]);
  }
  $("downloads").replaceChildren(...links.map(([href, name, text]) => {
    const a = document.createElement("a");
    Object.assign(a, { href, download: name, textContent: text });
    a.addEventListener("click", download);
    return a;
  }));
}

// a plain link downloads, unless the server wants the key: then fetched with it
async function download(event) {
  if (!sessionStorage.getItem(KEY)) return;
  event.preventDefault();
  const { href, download: name } = event.currentTarget;
  const response = await fetch(href, { headers: headers() });
  if (!response.ok) {
    showError(`${name}: ${response.status} ${response.statusText}`);
    return;
  }
  const url = URL.createObjectURL(await response.blob());
  Object.assign(document.createElement("a"), { href: url, download: name }).click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function showRanks() {
  const buttons = state.record.top.map((g, i) => {
    const button = document.createElement("button");
    button.type = "button";
    button.id = `rank-${i}`;
    button.textContent = `#${i} PM ${fmt(g.pm)}`;
    button.className = i === state.rank ? "current" : "";
    button.addEventListener("click", () => selectRank(i));
    return button;
  });
  $("ranks").replaceChildren(...buttons);
}

async function selectRank(rank) {
  state.rank = rank;
  const grasp = state.record.top[rank];
  showRanks();
  showMeasures(grasp);
  showVerdict(state.record, grasp);
  showDownloads();
  await viewer.load(sceneUrl(), (scene) => taskOverlay(state.record, $("frame").value, scene));
}

function choose(select, value) {
  if (typeof value !== "string") return; // an inline hand or task: nothing to pick
  if (![...select.options].some((o) => o.value === value)) select.add(new Option(value, value));
  select.value = value;
}

// the form as the plan was asked for (a plan opened by ?plan=<id>, as view does)
function showRequest(request) {
  choose($("mesh"), request.mesh);
  choose($("hand"), request.hand);
  choose($("task"), request.task ?? "");
  describeMesh();
  describeTask();
  for (const [name, field] of Object.entries(state.fields)) {
    const value = (request.options || {})[name];
    if (value === undefined) continue;
    const input = $(`option-${name}`);
    if (field.kind === "boolean") input.checked = value;
    else input.value = value ?? "";
  }
}

async function show(record) {
  state.record = record;
  if (record.request) showRequest(record.request);
  history.replaceState(null, "", `?plan=${record.id}`);
  if (!record.found) {
    showError(`no grasp found: ${record.reason}`);
    return;
  }
  const cut = record.budget_exhausted ? " (the time budget ran out)" : "";
  const task = record.task ? `, task ${record.task}` : "";
  $("status").textContent = `planned ${record.mesh} with ${record.hand}${task}${cut}`;
  await selectRank(0);
}

// ------------------------------------------------------------------------------------------
// the 3D view
// ------------------------------------------------------------------------------------------

class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xf4f6f8);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x888888, 2.0));
    const light = new THREE.DirectionalLight(0xffffff, 1.5);
    light.position.set(1, -2, 3);
    this.scene.add(light);
    this.camera = new THREE.PerspectiveCamera(40, canvas.clientWidth / canvas.clientHeight,
      0.001, 100);
    this.camera.up.set(0, 0, 1); // z up, as the samples and most mesh files stand
    this.camera.position.set(0.3, -0.4, 0.3);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener("change", () => this.render());
    this.loader = new GLTFLoader();
    this.grasp = null;
    this.render();
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }

  frame(object) {
    const box = new THREE.Box3().setFromObject(object);
    const centre = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length() || 0.1;
    this.controls.target.copy(centre);
    this.camera.position.copy(centre).add(new THREE.Vector3(0.6, -0.9, 0.55).multiplyScalar(size));
    this.camera.near = size / 100;
    this.camera.far = size * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();
  }

  // the GLB at url, and what decorate(scene) adds to it (the task ellipsoid)
  async load(url, decorate = null) {
    this.canvas.dataset.loading = url;
    this.loader.setRequestHeader(headers());
    const gltf = await this.loader.loadAsync(url);
    if (this.canvas.dataset.loading !== url) return; // a later choice won
    if (this.grasp) this.scene.remove(this.grasp);
    this.grasp = gltf.scene;
    if (decorate) decorate(this.grasp);
    this.scene.add(this.grasp);
    if (this.canvas.dataset.loaded === undefined) this.frame(this.grasp);
    this.render();
    this.canvas.dataset.loaded = url; // the tests wait for it
  }
}

// ------------------------------------------------------------------------------------------
// the task ellipsoid in the 3D view
// ------------------------------------------------------------------------------------------

const ELLIPSOID_COLOUR = 0x0097a7;
const ELLIPSOID_SIZE = 0.8; // its largest semi-axis, of half the object's bounding diagonal

// the plan's task entry: a library or custom task by id (GET /v1/tasks), or the inline entry
function taskEntry(record) {
  const task = (record.request || {}).task ?? record.task;
  if (!task) return null;
  if (typeof task === "object") return task;
  return state.tasks[task] ? state.tasks[task].entry : null;
}

// the 3x3 rotation from the task frame to the drawing frame (rows), and the centre of mass
function taskPlacement(record, entry, frame) {
  const X = record.X_MO || [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
  const R_MO = [0, 1, 2].map((i) => [0, 1, 2].map((j) => X[i][j]));
  const R_OM = [0, 1, 2].map((i) => [0, 1, 2].map((j) => X[j][i]));
  const I = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
  const atCom = (entry.frame || "mesh_at_com") === "mesh_at_com"; // M's axes, else O's
  if (frame === "M") return { R: atCom ? I : R_MO, centre: [X[0][3], X[1][3], X[2][3]] };
  return { R: atCom ? R_OM : I, centre: [0, 0, 0] };
}

// the force rows of the wrench ellipsoid's centre c, with the weight (Task.wrench_centre)
function forceCentre(entry, mass) {
  const k = (entry.dimension || 6) === 3 ? 2 : 3;
  const c = (entry.wrench.center || []).slice(0, k);
  while (c.length < k) c.push(0);
  const gravity = entry.wrench.gravity;
  if (gravity && mass) {
    const g = gravity.direction.slice(0, k);
    const norm = Math.hypot(...g) || 1;
    g.forEach((gi, i) => { c[i] -= mass * (gravity.acceleration ?? 9.81) * gi / norm; });
  }
  return c;
}

// the force part of the task's wrench ellipsoid (semi-axes f_x, f_y, f_z in N, along the task
// frame's axes), drawn at the object's centre of mass at a scale of metres per newton, and an
// arrow for its centre c (the weight the hand holds); the planar tasks' is flat (f_x, f_y)
function taskOverlay(record, frame, scene) {
  const entry = taskEntry(record);
  const legend = $("task-legend");
  legend.textContent = "";
  if (!entry) return;
  const planar = (entry.dimension || 6) === 3;
  const radii = entry.wrench.radii.slice(0, planar ? 2 : 3);
  const object = scene.getObjectByName("object") || scene;
  const box = new THREE.Box3().setFromObject(object);
  const reach = (box.getSize(new THREE.Vector3()).length() || 0.1) / 2;
  const metresPerNewton = (ELLIPSOID_SIZE * reach) / Math.max(...radii);
  const { R, centre } = taskPlacement(record, entry, frame);
  const turn = new THREE.Matrix4().set(
    R[0][0], R[0][1], R[0][2], 0, R[1][0], R[1][1], R[1][2], 0,
    R[2][0], R[2][1], R[2][2], 0, 0, 0, 0, 1,
  );
  const semi = planar ? [...radii, Math.min(...radii) * 0.02] : radii;
  const ellipsoid = new THREE.Mesh(
    new THREE.SphereGeometry(1, 48, 24),
    new THREE.MeshStandardMaterial({
      color: ELLIPSOID_COLOUR, transparent: true, opacity: 0.22, depthWrite: false,
      side: THREE.DoubleSide,
    }),
  );
  ellipsoid.name = "task-ellipsoid";
  ellipsoid.position.set(...centre);
  ellipsoid.quaternion.setFromRotationMatrix(turn);
  ellipsoid.scale.set(...semi.map((r) => r * metresPerNewton));
  ellipsoid.userData = { radii, metresPerNewton, frame: entry.frame || "mesh_at_com", R, centre };
  const outline = new THREE.LineSegments(
    new THREE.WireframeGeometry(new THREE.SphereGeometry(1, 16, 8)),
    new THREE.LineBasicMaterial({ color: ELLIPSOID_COLOUR, transparent: true, opacity: 0.35 }),
  );
  ellipsoid.add(outline); // drawn with the ellipsoid's own scale and turn
  scene.add(ellipsoid);
  const c = forceCentre(entry, record.mass);
  const size = Math.hypot(...c);
  if (size > 0) {
    const local = new THREE.Vector3(c[0], c[1], c[2] ?? 0).applyMatrix4(turn).normalize();
    const arrow = new THREE.ArrowHelper(local, new THREE.Vector3(...centre),
      size * metresPerNewton, ELLIPSOID_COLOUR);
    arrow.name = "task-centre";
    scene.add(arrow);
  }
  const mm = Number((1000 * metresPerNewton).toPrecision(3));
  legend.textContent = `Task ellipsoid (cyan): the forces of task ${entry.id}'s wrench ` +
    `ellipsoid A, semi-axes ${radii.map(fmt).join(", ")} N along its frame's axes, drawn at ` +
    `the centre of mass, 1 N = ${mm} mm` +
    (size > 0 ? `; the arrow is its centre c, ${fmt(size)} N (the weight held)` : "") +
    (planar ? "; planar: f_x, f_y" : "; its moments and the twist ellipsoid are in words " +
      "under Task");
}

// ------------------------------------------------------------------------------------------
// the jobs, and the start
// ------------------------------------------------------------------------------------------

async function loadJobs() {
  try {
    const { data } = await call("/v1/jobs");
    table($("jobs-table"), ["job", "state", "done", "failed", "found", "progress", "ETA (s)"],
      data.jobs.map((j) => [j.id.slice(0, 8), j.state, `${j.done}/${j.total}`, j.failed, j.found,
        `${Math.round(100 * j.progress)} %`, j.eta_seconds === null ? "" : Math.round(j.eta_seconds)]));
  } catch (error) {
    $("jobs-table").replaceChildren(document.createTextNode(`jobs: ${error.message}`));
  }
}

let viewer = null;

async function loadChoices() {
  await Promise.all([loadMeshes(), loadHands(), loadTasks(), loadOptions()]);
  $("plan-button").disabled = false;
}

async function useKey() {
  const key = $("api-key").value.trim();
  if (key) sessionStorage.setItem(KEY, key);
  else sessionStorage.removeItem(KEY);
  clearMessages();
  try {
    await loadChoices();
  } catch (error) {
    showError(error);
  }
  loadJobs();
}

async function start() {
  viewer = new Viewer($("scene"));
  state.viewer = viewer;
  $("mesh").addEventListener("change", describeMesh);
  $("task").addEventListener("change", describeTask);
  $("upload").addEventListener("submit", upload);
  $("plan-button").addEventListener("click", startPlan);
  $("cancel-button").addEventListener("click", cancelPlan);
  $("frame").addEventListener("change", () => state.record && selectRank(state.rank));
  $("api-key").value = sessionStorage.getItem(KEY) || "";
  $("api-key").addEventListener("change", useKey);
  try {
    await loadChoices();
    const planId = new URLSearchParams(window.location.search).get("plan");
    if (planId) await show((await call(`/v1/plans/${encodeURIComponent(planId)}`)).data);
  } catch (error) {
    showError(error);
  }
  loadJobs();
  setInterval(loadJobs, JOBS_MS);
  document.body.dataset.ready = "true";
}

start();
