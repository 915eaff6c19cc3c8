// volskin preview: plays the baked glTF with three.js, plain LBS (the same file with the corrective
// morph weights held at 0) beside the corrected creature, and measures the volume of the drawn
// mesh on every baked frame of every clip.
//
// A classic script on purpose: a page opened from file:// may not load ES modules or fetch files,
// so three.js arrives as module sources in preview/three.js (loaded here through blob: URLs), the
// data in preview/data.js and the glTF, base64, in preview/model.js.
'use strict';

(function () {
  const $ = (id) => document.getElementById(id);
  const data = window.VOLSKIN_PREVIEW;
  const statusEl = $('status');

  // --- three.js from its module sources -----------------------------------------------------

  /** Imports three.js and its add-ons from window.VOLSKIN_THREE.modules (path in the npm package →
   *  source): each module becomes a blob: URL once its imports are rewritten to theirs. */
  async function loadThree() {
    const sources = window.VOLSKIN_THREE.modules;
    const urls = new Map();
    const visiting = new Set();
    const resolve = (spec, from) => {
      if (spec === 'three') return 'build/three.module.js';
      if (spec.startsWith('three/addons/')) return 'examples/jsm/' + spec.slice('three/addons/'.length);
      if (!spec.startsWith('./') && !spec.startsWith('../')) return null;
      const parts = from.split('/');
      parts.pop();
      for (const piece of spec.split('/')) {
        if (piece === '..') parts.pop();
        else if (piece !== '.' && piece !== '') parts.push(piece);
      }
      return parts.join('/');
    };
    const pattern = /(\bfrom\s*|\bimport\s*\(?\s*)(['"])([^'"\n]+)\2/g;
    // A specifier met again while its module is being rewritten (a doc comment naming its own
    // module: "@three_import import … from 'three/addons/…'") is left as it is.
    const urlOf = (key) => {
      if (urls.has(key)) return urls.get(key);
      visiting.add(key);
      const text = sources[key].replace(pattern, (match, head, quote, spec) => {
        const dependency = resolve(spec, key);
        const known = dependency !== null && dependency in sources && !visiting.has(dependency);
        return known ? head + quote + urlOf(dependency) + quote : match;
      });
      visiting.delete(key);
      const url = URL.createObjectURL(new Blob([text, '\n//# sourceURL=three/' + key], {type: 'text/javascript'}));
      urls.set(key, url);
      return url;
    };
    // Keep in step with three_entries in src/pipeline/preview.cpp.
    const [core, gltf, orbit] = await Promise.all([
      import(urlOf('build/three.module.js')),
      import(urlOf('examples/jsm/loaders/GLTFLoader.js')),
      import(urlOf('examples/jsm/controls/OrbitControls.js')),
    ]);
    return Object.assign({}, core, {GLTFLoader: gltf.GLTFLoader, OrbitControls: orbit.OrbitControls});
  }

  function decodeBase64(text) {
    const binary = atob(text);
    const bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; ++i) bytes[i] = binary.charCodeAt(i);
    return bytes.buffer;
  }

  // --- colours ------------------------------------------------------------------------------

  const heatStops = ['#30123b', '#4662d7', '#36aaf9', '#1ae4b6', '#72fe5e', '#c8ef34', '#faba39', '#f66b19', '#ca2a04', '#7a0403'];
  const regionPalette = ['#4e79a7', '#f28e2b', '#e15759', '#76b7b2', '#59a14f', '#edc948', '#b07aa1', '#ff9da7',
                         '#9c755f', '#bab0ac', '#1f77b4', '#aec7e8', '#ffbb78', '#98df8a', '#c5b0d5', '#c49c94'];
  const uncorrectedColour = '#7a7f86';

  // --- zone frames (shape control) ----------------------------------------------------------

  const axisColours = ['#ff4f4f', '#49e04f', '#4f8fff'];  // a0 along the bone, a1 the bend axis, a2 the third axis
  const profileColour = '#ffffff', boneColour = '#aab4bf';
  const axisNames = ['a0 along the bone', 'a1 bend axis', 'a2 third axis'];

  // Small 3-vector and 3×3 (row-major) arithmetic in double precision, as src/core/corrector/shape_control.cpp has it.
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const scaled = (a, k) => [a[0] * k, a[1] * k, a[2] * k];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => Math.hypot(a[0], a[1], a[2]);
  const unit = (a) => scaled(a, 1 / norm(a));
  const times = (m, v) => m.map((row) => dot(row, v));
  const product = (a, b) => a.map((row) => [0, 1, 2].map((c) => row[0] * b[0][c] + row[1] * b[1][c] + row[2] * b[2][c]));
  const inverse3 = (m) => {
    const c0 = cross(m[1], m[2]), c1 = cross(m[2], m[0]), c2 = cross(m[0], m[1]);
    const det = dot(m[0], c0);
    return [[c0[0] / det, c1[0] / det, c2[0] / det], [c0[1] / det, c1[1] / det, c2[1] / det], [c0[2] / det, c1[2] / det, c2[2] / det]];
  };
  /** A unit vector perpendicular to unit d, the same for the same d (as the bake's fallback). */
  const perpendicular = (d) => {
    const least = Math.abs(d[0]) <= Math.abs(d[1]) && Math.abs(d[0]) <= Math.abs(d[2]) ? 0 : Math.abs(d[1]) <= Math.abs(d[2]) ? 1 : 2;
    const e = [0, 0, 0];
    e[least] = 1;
    return unit(cross(d, e));
  };
  /** The linear part of a THREE.Matrix4, row-major; and a point through the whole matrix. */
  const linear = (m) => { const e = m.elements; return [[e[0], e[4], e[8]], [e[1], e[5], e[9]], [e[2], e[6], e[10]]]; };
  const transform = (m, v) => { const e = m.elements; return [0, 1, 2].map((r) => e[r] * v[0] + e[4 + r] * v[1] + e[8 + r] * v[2] + e[12 + r]); };

  /** The articulation frame (a0, a1, a2) of zone f, stored space, for the joints' linear skinning
   *  matrices L(j): what ShapeCorrector::frame computes for the bake. */
  function articulationFrame(f, L) {
    const Lj = L(f.joint), Lp = f.parent >= 0 ? L(f.parent) : Lj;
    const [, J, C] = f.axis;
    let bone = f.child >= 0 || f.parent >= 0 ? sub(C, J) : [0, 1, 0];
    if (!(norm(bone) > 0)) bone = [0, 1, 0];
    const d = unit(times(f.child >= 0 ? Lj : Lp, bone));
    // The joint's rotation relative to its parent, in bind space: its axis is the bend axis.
    const rel = product(inverse3(Lp), Lj);
    let axis = [rel[2][1] - rel[1][2], rel[0][2] - rel[2][0], rel[1][0] - rel[0][1]];
    const boneUnit = unit(bone);
    axis = sub(axis, scaled(boneUnit, dot(axis, boneUnit)));
    if (!(norm(axis) > 1e-6)) axis = perpendicular(boneUnit);
    let b = times(Lp, unit(axis));
    b = unit(sub(b, scaled(d, dot(b, d))));
    if (!(norm(b) > 0)) b = perpendicular(d);
    return [d, b, cross(d, b)];
  }

  /** g(s) of a piecewise-linear profile, constant beyond its ends (profile_at). */
  function profileAt(profile, s) {
    if (s <= profile[0][0]) return profile[0][1];
    for (let i = 1; i < profile.length; ++i)
      if (s <= profile[i][0]) return profile[i - 1][1] + (s - profile[i - 1][0]) / (profile[i][0] - profile[i - 1][0]) * (profile[i][1] - profile[i - 1][1]);
    return profile[profile.length - 1][1];
  }

  /** The zone frames of the shape-controlled zones (data.parts[].shapeFrames) drawn on every model
   *  as it is posed, on top of the creature: per zone its axes a0, a1, a2 as arrows from the joint
   *  (longer where the preset's share μ is larger), the bone through the zone (s = 0 the middle of
   *  the parent bone, 0.5 the joint, 1 the middle of the child bone) and the profile g(s) over it,
   *  raised along a2. `size()` is the creature's diagonal. */
  function zoneFrames(THREE, data, models, size) {
    const zones = [];
    data.parts.forEach((part, p) => (part.shapeFrames || []).forEach((frame) => zones.push({p, frame})));
    const group = new THREE.Group();
    group.visible = false;
    const shaft = new THREE.CylinderGeometry(1, 1, 1, 10).translate(0, 0.5, 0);
    const head = new THREE.ConeGeometry(1, 1, 14).translate(0, 0.5, 0);
    const material = (c) => new THREE.MeshBasicMaterial({color: c, depthTest: false, depthWrite: false, transparent: true});
    const axisMaterials = axisColours.map(material), profileMaterial = material(profileColour), boneMaterial = material(boneColour);
    const samples = 40;
    const up = new THREE.Vector3(0, 1, 0), direction = new THREE.Vector3();
    const piece = (geometry, mat, parent) => {
      const mesh = new THREE.Mesh(geometry, mat);
      mesh.renderOrder = 10;
      mesh.frustumCulled = false;
      parent.add(mesh);
      return mesh;
    };
    /** Places a unit piece from a to b (world) with radius r. */
    const place = (mesh, a, b, r) => {
      const length = norm(sub(b, a));
      mesh.visible = length > 0;
      if (!mesh.visible) return;
      mesh.position.set(a[0], a[1], a[2]);
      mesh.quaternion.setFromUnitVectors(up, direction.set(b[0] - a[0], b[1] - a[1], b[2] - a[2]).normalize());
      mesh.scale.set(r, length, r);
    };
    const drawn = models.map((model) => {
      const holder = new THREE.Group();
      group.add(holder);
      return {model, holder, zones: zones.map(() => {
        const zone = new THREE.Group();
        holder.add(zone);
        return {zone, shafts: axisMaterials.map((m) => piece(shaft, m, zone)), heads: axisMaterials.map((m) => piece(head, m, zone)),
                bone: [piece(shaft, boneMaterial, zone), piece(shaft, boneMaterial, zone)],
                profile: Array.from({length: samples}, () => piece(shaft, profileMaterial, zone))};
      })};
    });
    const skinMatrix = new THREE.Matrix4();
    /** Zone z of a model as posed: its origin, axes and bone points, world space. */
    function posed(model, z) {
      const {p, frame: f} = zones[z];
      const mesh = model.parts[p].meshes[0].object;
      const skeleton = mesh.skeleton;
      const skin = (j) => skinMatrix.multiplyMatrices(mesh.bindMatrixInverse, skeleton.bones[j].matrixWorld)
        .multiply(skeleton.boneInverses[j]).multiply(mesh.bindMatrix);
      const world = mesh.matrixWorld, worldLinear = linear(world);
      const axes = articulationFrame(f, (j) => linear(skin(j))).map((a) => unit(times(worldLinear, a)));
      const [P, J, C] = f.axis;
      const at = (j, x) => transform(world, transform(skin(j), x));
      const parentSide = f.parent >= 0 ? f.parent : f.joint;
      const origin = at(f.joint, J);
      const start = at(parentSide, scaled(add(P, J), 0.5)), end = at(f.joint, scaled(add(J, C), 0.5));
      const jointWorld = skeleton.bones[f.joint].getWorldPosition(new THREE.Vector3());
      return {origin, axes, start, joint: at(parentSide, J), end, jointWorld: [jointWorld.x, jointWorld.y, jointWorld.z]};
    }
    /** Poses every drawn zone frame with its model's skeleton; returns the corrected model's, its
     *  points (origin, jointWorld: the joint bone's world position) relative to the model's holder. */
    function update() {
      const r = 0.0032 * size();
      const published = [];
      for (const {model, holder, zones: pieces} of drawn) {
        holder.visible = model.holder.visible;
        pieces.forEach((piecesOf, z) => {
          const f = zones[z].frame;
          const q = posed(model, z);
          // The zone's half-length, at least 5 % of the creature: the arrows' and the profile's scale.
          const half = Math.max(0.5 * (norm(sub(q.joint, q.start)) + norm(sub(q.end, q.origin))), 0.05 * size());
          const most = Math.max(...f.shares) || 1;
          q.axes.forEach((a, k) => {
            const length = half * (0.35 + 0.65 * f.shares[k] / most);
            const tip = add(q.origin, scaled(a, length)), neck = add(q.origin, scaled(a, length - 5 * r));
            place(piecesOf.shafts[k], q.origin, neck, r);
            place(piecesOf.heads[k], neck, tip, 2.4 * r);
          });
          place(piecesOf.bone[0], q.start, q.joint, 0.6 * r);
          place(piecesOf.bone[1], q.origin, q.end, 0.6 * r);
          const gMost = Math.max(...f.profile.map((pt) => pt[1])) || 1;
          const along = (s) => {
            const base = s <= 0.5 ? add(q.start, scaled(sub(q.joint, q.start), 2 * s)) : add(q.origin, scaled(sub(q.end, q.origin), 2 * s - 1));
            return add(base, scaled(q.axes[2], 0.6 * half * profileAt(f.profile, s) / gMost));
          };
          for (let i = 0; i < samples; ++i) place(piecesOf.profile[i], along(i / samples), along((i + 1) / samples), 0.7 * r);
          const at = model.holder.position, local = (v) => [v[0] - at.x, v[1] - at.y, v[2] - at.z];
          if (model.corrective) published.push({region: f.region, preset: f.preset, shares: f.shares, joint: f.joint,
                                                origin: local(q.origin), axes: q.axes, jointWorld: local(q.jointWorld),
                                                drawn: holder.visible && group.visible});
        });
      }
      return published;
    }
    return {zones, group, update};
  }

  // --- the page -----------------------------------------------------------------------------

  async function main() {
    const THREE = await loadThree();
    const model = window.VOLSKIN_MODEL;
    const buffer = decodeBase64(model.base64);
    const externalImages = new Set();
    // Images through <img> elements (TextureLoader) rather than ImageBitmapLoader: the same
    // pixels, and a headless Chromium run with --virtual-time-budget waits for them. Images in
    // files of their own cannot be read by a page opened from disk: they are left out (noted).
    const imageLoader = new THREE.TextureLoader();
    const parse = () => new Promise((resolve, reject) => {
      const loader = new THREE.GLTFLoader();
      loader.register((parser) => ({
        name: 'volskin_image_elements',
        loadTexture(textureIndex) {
          const texture = parser.json.textures[textureIndex];
          if (texture.source === undefined) return null;
          const uri = (parser.json.images[texture.source] || {}).uri;
          if (uri && !uri.startsWith('data:')) {
            externalImages.add(uri);
            return Promise.resolve(null);
          }
          return parser.loadTextureImage(textureIndex, texture.source, imageLoader);
        },
      }));
      loader.parse(buffer.slice(0), '', resolve, reject);
    });
    // Two copies on screen, two more that the measurements pose, so that the page stays usable meanwhile.
    const [lbsGltf, correctedGltf, lbsProbeGltf, correctedProbeGltf] = await Promise.all([parse(), parse(), parse(), parse()]);

    const heat = heatStops.map((c) => new THREE.Color(c));
    const heatColour = (v, out) => {
      const x = Math.min(Math.max(v, 0), 1) * (heat.length - 1);
      const i = Math.min(Math.floor(x), heat.length - 2);
      return out.copy(heat[i]).lerp(heat[i + 1], x - i);
    };
    const regionColour = (g) => (g < 0 || !data.regions[g].corrected ? uncorrectedColour : regionPalette[g % regionPalette.length]);
    const regionColours = data.regions.map((r, g) => new THREE.Color(regionColour(g)));
    const greyColour = new THREE.Color(uncorrectedColour);

    /** One skinned part of a loaded glTF: its three.js meshes (one per primitive) and where each
     *  render vertex lives. */
    function bindPart(gltf, part) {
      const associations = gltf.parser.associations;
      const meshes = [];
      gltf.scene.traverse((object) => {
        if (!object.isMesh) return;
        const mesh = associations.get(object);
        if (!mesh || mesh.meshes !== part.mesh) return;
        const node = associations.get(mesh.nodes !== undefined ? object : object.parent);
        if (!node || node.nodes !== part.node) return;
        const range = part.primitives.find((p) => p.primitive === mesh.primitives);
        if (!range) return;
        if (object.geometry.attributes.position.count !== range.count)
          throw new Error(`node ${part.node} primitive ${range.primitive}: three.js has ${object.geometry.attributes.position.count} vertices, the bake ${range.count}`);
        object.frustumCulled = false;  // skinned bounds do not follow the animation
        meshes.push({object, first: range.first, count: range.count, material: object.material,
                     colours: null, originalColours: object.geometry.getAttribute('color')});
      });
      const total = part.gamma.length;
      const owner = new Int32Array(total).fill(-1);
      for (let m = 0; m < meshes.length; ++m) owner.fill(m, meshes[m].first, meshes[m].first + meshes[m].count);
      const used = [...new Set(part.triangles)].sort((a, b) => a - b);
      const compact = new Map(used.map((r, i) => [r, i]));
      const triangles = Int32Array.from(part.triangles, (r) => compact.get(r));
      for (const r of used) if (owner[r] < 0) throw new Error(`node ${part.node}: render vertex ${r} is in no primitive three.js loaded`);
      return {data: part, meshes, owner, used: Int32Array.from(used), triangles, points: new Float64Array(3 * used.length),
              targets: part.targets};
    }

    class Model {
      constructor(gltf, corrective) {
        this.gltf = gltf;
        this.corrective = corrective;
        this.holder = new THREE.Group();
        this.holder.add(gltf.scene);
        this.mixer = new THREE.AnimationMixer(gltf.scene);
        this.actions = data.clips.map((c) => this.mixer.clipAction(gltf.animations[c.index]));
        this.current = -1;
        this.parts = data.parts.map((p) => bindPart(gltf, p));
        this.vertex = new THREE.Vector3();
      }
      /** The pose at time t (seconds, the file's clock) of clip c, as an engine draws it. */
      pose(c, t) {
        if (c !== this.current) {
          this.mixer.stopAllAction();
          this.actions[c].reset().play();
          this.current = c;
        }
        this.actions[c].time = t;
        this.mixer.update(0);
        if (!this.corrective)
          for (const part of this.parts)
            for (const m of part.meshes) {
              const influences = m.object.morphTargetInfluences;
              if (influences) for (let k = influences.length - part.targets; k < influences.length; ++k) influences[k] = 0;
            }
        this.holder.updateMatrixWorld(true);
      }
      /** World position of render vertex r of part p, relative to this model's holder. */
      position(part, r, out) {
        const m = part.meshes[part.owner[r]];
        m.object.getVertexPosition(r - m.first, out).applyMatrix4(m.object.matrixWorld);
        return out.sub(this.holder.position);
      }
      /** Volume of the drawn mesh: Σ det/6 over the volume triangles (relative to their centroid). */
      volume() {
        let total = 0;
        for (const part of this.parts) {
          const p = part.points;
          let cx = 0, cy = 0, cz = 0;
          for (let i = 0; i < part.used.length; ++i) {
            const v = this.position(part, part.used[i], this.vertex);
            p[3 * i] = v.x; p[3 * i + 1] = v.y; p[3 * i + 2] = v.z;
            cx += v.x; cy += v.y; cz += v.z;
          }
          const n = Math.max(part.used.length, 1);
          cx /= n; cy /= n; cz /= n;
          const t = part.triangles;
          let sum = 0;
          for (let f = 0; f < t.length; f += 3) {
            const a = 3 * t[f], b = 3 * t[f + 1], c = 3 * t[f + 2];
            const ax = p[a] - cx, ay = p[a + 1] - cy, az = p[a + 2] - cz;
            const bx = p[b] - cx, by = p[b + 1] - cy, bz = p[b + 2] - cz;
            const qx = p[c] - cx, qy = p[c + 1] - cy, qz = p[c + 2] - cz;
            sum += ax * (by * qz - bz * qy) + ay * (bz * qx - bx * qz) + az * (bx * qy - by * qx);
          }
          total += sum / 6;
        }
        return total;
      }
    }

    const lbs = new Model(lbsGltf, false);
    const corrected = new Model(correctedGltf, true);
    const models = [lbs, corrected];
    const probe = {lbs: new Model(lbsProbeGltf, false), corrected: new Model(correctedProbeGltf, true)};

    // --- scene ---
    const view = $('view');
    const scene = new THREE.Scene();
    scene.background = new THREE.Color('#3a4048');
    scene.add(new THREE.HemisphereLight('#ffffff', '#3b3f45', 2.2));
    const sun = new THREE.DirectionalLight('#ffffff', 2.2);
    scene.add(sun);
    scene.add(lbs.holder, corrected.holder);
    const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
    let renderer = null;
    try {
      renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
      renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
      view.prepend(renderer.domElement);
    } catch (error) {
      $('message').textContent = 'WebGL is not available in this browser: the volumes are still measured below.';
    }
    const controls = renderer ? new THREE.OrbitControls(camera, renderer.domElement) : null;

    state.clip = 0;
    state.frame = 0;
    state.time = data.clips.length ? data.clips[0].times[0] : 0;
    for (const m of models) if (data.clips.length) m.pose(0, state.time);
    // The creature's extent (first frame; after the measurements, every baked frame) decides the
    // gap between the two copies and the camera: it is looked at from its side.
    const box = new THREE.Box3().setFromObject(corrected.gltf.scene, true);
    if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
    const size = new THREE.Vector3(), centre = new THREE.Vector3();
    const screenRight = new THREE.Vector3(), viewDirection = new THREE.Vector3();
    let diagonal = 1, alongX = true, gap = 1;
    function fitTo(extent) {
      box.copy(extent);
      box.getSize(size);
      box.getCenter(centre);
      diagonal = size.length() || 1;
      alongX = size.x >= size.z;
      gap = (alongX ? size.x : size.z) * 1.1 + 0.05 * diagonal;
      screenRight.set(alongX ? 1 : 0, 0, alongX ? 0 : -1);
      if (state.top) {  // from above: the creature's length across the view, its left side up
        viewDirection.set(0, 1, 0);
        camera.up.set(alongX ? 0 : -1, 0, alongX ? -1 : 0);
      } else {
        viewDirection.set(alongX ? 0 : 1, 0.28, alongX ? 1 : 0).addScaledVector(screenRight, -0.12).normalize();
        camera.up.set(0, 1, 0);
      }
    }
    fitTo(box);
    const extent = box.clone();
    const frames = zoneFrames(THREE, data, models, () => diagonal);
    scene.add(frames.group);

    function layout() {
      const side = state.layout === 'side';
      lbs.holder.position.copy(centre).setY(0).negate();
      corrected.holder.position.copy(lbs.holder.position);
      if (side) {
        lbs.holder.position.addScaledVector(screenRight, -gap / 2);
        corrected.holder.position.addScaledVector(screenRight, gap / 2);
      }
      lbs.holder.visible = side || !state.showCorrected;
      corrected.holder.visible = side || state.showCorrected;
      $('swap').hidden = side || state.bare;
      $('swap').textContent = state.showCorrected ? 'showing corrected' : 'showing plain LBS';
      for (const m of models) m.holder.updateMatrixWorld(true);
      requestRender();
    }

    function frameCamera() {
      const width = (state.layout === 'side' ? gap : 0) + (alongX ? size.x : size.z);
      const across = alongX ? size.z : size.x;
      const height = state.top ? across : size.y, depth = state.top ? size.y : across;
      const tanHalf = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
      const distance = 1.08 * Math.max(height / 2 / tanHalf, width / 2 / (tanHalf * camera.aspect)) + depth / 2;
      const target = new THREE.Vector3(0, centre.y, 0);
      camera.position.copy(target).addScaledVector(viewDirection, distance);
      camera.near = distance / 100;
      camera.far = distance * 100;
      camera.updateProjectionMatrix();
      if (controls) {
        controls.target.copy(target);
        controls.update();
      }
      sun.position.copy(camera.position).add(new THREE.Vector3(0, distance, 0));
      requestRender();
    }

    function resize() {
      const width = view.clientWidth, height = view.clientHeight;
      if (renderer) renderer.setSize(width, height);
      camera.aspect = width / Math.max(height, 1);
      camera.updateProjectionMatrix();
      requestRender();
    }

    // --- colours on the meshes ---
    const colour = new THREE.Color();
    const materials = new Map();
    function colourMaterial(original) {
      if (!materials.has(original))
        materials.set(original, new THREE.MeshLambertMaterial({vertexColors: true, flatShading: !!original.flatShading,
                                                               side: original.side}));
      return materials.get(original);
    }
    function applyColourMode() {
      for (const model of models)
        for (const part of model.parts)
          for (const m of part.meshes) {
            const geometry = m.object.geometry;
            if (state.colour === 'material') {
              m.object.material = m.material;
              if (m.originalColours) geometry.setAttribute('color', m.originalColours);
              else geometry.deleteAttribute('color');
              continue;
            }
            if (!m.colours) m.colours = new THREE.BufferAttribute(new Float32Array(3 * m.count), 3);
            geometry.setAttribute('color', m.colours);
            m.object.material = Array.isArray(m.material) ? m.material.map(colourMaterial) : colourMaterial(m.material);
            const a = m.colours.array;
            for (let i = 0; i < m.count; ++i) {
              const r = m.first + i;
              if (state.colour === 'gamma') heatColour(part.data.gamma[r], colour);
              else if (state.colour === 'profile') {
                const g = part.data.shapeProfile ? part.data.shapeProfile[r] : -1;
                if (g < 0) colour.copy(greyColour);
                else heatColour(g, colour);
              }
              else if (state.colour === 'region') colour.copy(part.data.region[r] < 0 ? greyColour : regionColours[part.data.region[r]]);
              else colour.setRGB(0, 0, 0);
              a[3 * i] = colour.r; a[3 * i + 1] = colour.g; a[3 * i + 2] = colour.b;
            }
            m.colours.needsUpdate = true;
          }
      if (state.colour === 'displacement') updateDisplacement();
      drawLegend();
      requestRender();
    }
    const displacementScale = data.maxDisplacement > 0 ? data.maxDisplacement : 1;
    const pc = new THREE.Vector3(), pl = new THREE.Vector3();
    /** Colours both meshes by |corrected − LBS| of each render vertex, world units. */
    function updateDisplacement() {
      for (let p = 0; p < corrected.parts.length; ++p) {
        const cp = corrected.parts[p], lp = lbs.parts[p];
        for (let k = 0; k < cp.meshes.length; ++k) {
          const m = cp.meshes[k];
          const a = m.colours.array;
          for (let i = 0; i < m.count; ++i) {
            const r = m.first + i;
            const d = corrected.position(cp, r, pc).distanceTo(lbs.position(lp, r, pl));
            heatColour(d / displacementScale, colour);
            a[3 * i] = colour.r; a[3 * i + 1] = colour.g; a[3 * i + 2] = colour.b;
          }
          m.colours.needsUpdate = true;
          const twin = lp.meshes[k];
          twin.colours.array.set(a);
          twin.colours.needsUpdate = true;
        }
      }
    }

    function drawLegend() {
      const legend = $('legend');
      const gradient = `linear-gradient(to right, ${heatStops.join(', ')})`;
      if (state.colour === 'gamma') {
        legend.innerHTML = `<div>&gamma; = how freely a vertex may move (1 &minus; max skin weight, shaped)</div>
          <div class="bar" style="background:${gradient}"></div><div class="ends"><span>0 (rigid)</span><span>0.5</span><span>1</span></div>`;
      } else if (state.colour === 'profile') {
        legend.innerHTML = `<div>shape control: the zone's profile g(s) over its largest value (grey: not shape-controlled)</div>
          <div class="bar" style="background:${gradient}"></div><div class="ends"><span>0</span><span>0.5</span><span>1</span></div>`;
      } else if (state.colour === 'displacement') {
        const unit = (v) => v.toPrecision(3);
        legend.innerHTML = `<div>displacement |corrected &minus; LBS| (world units)</div>
          <div class="bar" style="background:${gradient}"></div>
          <div class="ends"><span>0</span><span>${unit(displacementScale / 2)}</span><span>${unit(displacementScale)}
          (${(100 * displacementScale / diagonal).toFixed(2)} % of the diagonal)</span></div>`;
      } else if (state.colour === 'region') {
        const items = data.regions.slice(0, 24).map((r, g) =>
          `<span class="item"><span class="swatch" style="background:${regionColour(g)}"></span>${escapeHtml(r.name)}</span>`);
        if (data.regions.length > 24) items.push(`<span class="item">&hellip; ${data.regions.length - 24} more</span>`);
        items.push(`<span class="item"><span class="swatch" style="background:${uncorrectedColour}"></span>plain LBS</span>`);
        legend.innerHTML = `<div>regions (each keeps its own volume)</div><div>${items.join(' ')}</div>`;
      } else {
        legend.innerHTML = '';
      }
    }

    // --- render ---
    let renderPending = false;
    function requestRender() {
      if (renderPending || !renderer) return;
      renderPending = true;
      requestAnimationFrame(() => {
        renderPending = false;
        render();
      });
    }
    const tagPoint = new THREE.Vector3();
    function render() {
      if (!renderer) return;
      if (state.frames) frames.update();
      renderer.render(scene, camera);
      for (const [model, id] of [[lbs, 'tag-lbs'], [corrected, 'tag-corrected']]) {
        const tag = $(id);
        tag.style.display = model.holder.visible && !state.bare ? '' : 'none';
        if (state.top)  // above the creature on screen: along the camera's up, beyond its width
          tagPoint.copy(centre).addScaledVector(camera.up, 0.5 * (alongX ? size.z : size.x) + 0.04 * diagonal);
        else
          tagPoint.copy(centre).setY(box.max.y + 0.04 * diagonal);
        tagPoint.add(model.holder.position).project(camera);
        tag.style.left = `${(tagPoint.x + 1) / 2 * view.clientWidth}px`;
        tag.style.top = `${(1 - tagPoint.y) / 2 * view.clientHeight}px`;
      }
    }

    // --- playback ---
    function setPose(c, t) {
      for (const m of models) m.pose(c, t);
      if (state.colour === 'displacement') updateDisplacement();
    }
    function showFrame() {
      const clip = data.clips[state.clip];
      if (!clip) return;
      setPose(state.clip, state.time);
      $('timeline').value = String(state.frame);
      $('time').textContent = `t = ${state.time.toFixed(3)} s  frame ${state.frame + 1} / ${clip.times.length}`;
      drawCurve();
      requestRender();
    }
    function nearestFrame(clip, t) {
      let best = 0;
      for (let f = 1; f < clip.times.length; ++f) if (Math.abs(clip.times[f] - t) < Math.abs(clip.times[best] - t)) best = f;
      return best;
    }
    /** The frame where plain LBS changes the volume most. */
    function worstFrame(clip) {
      let worst = 0;
      if (clip)
        for (let f = 0; f < clip.times.length; ++f)
          if (Math.abs(clip.lbs[f] / clip.rest[f] - 1) > Math.abs(clip.lbs[worst] / clip.rest[worst] - 1)) worst = f;
      return worst;
    }
    function setClip(c) {
      if (!data.clips[c]) return;
      state.clip = c;
      $('clip').value = String(c);
      $('timeline').max = String(data.clips[c].times.length - 1);
      for (const row of document.querySelectorAll('tr.clip')) row.classList.toggle('current', Number(row.dataset.clip) === c);
      setFrame(0);
    }
    function setFrame(f) {
      const clip = data.clips[state.clip];
      if (!clip) return;
      state.frame = Math.min(Math.max(Math.round(f), 0), clip.times.length - 1);
      state.time = clip.times[state.frame];
      showFrame();
    }
    function setPlaying(on) {
      state.playing = on && !!data.clips.length;
      $('play').textContent = state.playing ? 'pause' : 'play';
      lastTick = performance.now();
    }
    let lastTick = performance.now();
    function tick(now) {
      const dt = Math.min((now - lastTick) / 1000, 0.1);
      lastTick = now;
      const clip = data.clips[state.clip];
      if (state.playing && clip) {
        const start = clip.times[0], end = clip.times[clip.times.length - 1];
        state.time += dt;
        if (state.time > end) state.time = end > start ? start + (state.time - end) % (end - start) : start;
        state.frame = nearestFrame(clip, state.time);
        showFrame();
      }
      requestAnimationFrame(tick);
    }

    // --- volume curve ---
    const curve = $('curve');
    function drawCurve() {
      const clip = data.clips[state.clip];
      const ratio = curve.clientWidth ? window.devicePixelRatio || 1 : 1;
      const width = curve.clientWidth, height = curve.clientHeight;
      if (curve.width !== Math.round(width * ratio) || curve.height !== Math.round(height * ratio)) {
        curve.width = Math.round(width * ratio);
        curve.height = Math.round(height * ratio);
      }
      const g = curve.getContext('2d');
      g.setTransform(ratio, 0, 0, ratio, 0, 0);
      g.clearRect(0, 0, width, height);
      if (!clip || clip.times.length === 0) return;
      const region = state.curveRegion;
      const series = (key) => clip.times.map((t, f) => region < 0
        ? (clip.rest[f] ? 100 * (clip[key][f] / clip.rest[f] - 1) : 0)
        : 100 * (clip.regions[region][key][f] - 1));
      const lbsSeries = series('lbs'), correctedSeries = series('corrected');
      const measured = region < 0 ? state.measured[state.clip] : null;
      const drawn = measured ? measured.filter((v) => v !== undefined).map((v) => 100 * v) : [];
      let lo = Math.min(0, ...lbsSeries, ...correctedSeries, ...drawn), hi = Math.max(0, ...lbsSeries, ...correctedSeries, ...drawn);
      if (hi - lo < 0.2) { lo -= 0.1; hi += 0.1; }
      const pad = 0.08 * (hi - lo);
      lo -= pad; hi += pad;
      const left = 58, right = 14, top = 24, bottom = 22;
      const t0 = clip.times[0], t1 = clip.times[clip.times.length - 1];
      const x = (t) => left + (t1 > t0 ? (t - t0) / (t1 - t0) : 0.5) * (width - left - right);
      const y = (v) => top + (hi - v) / (hi - lo) * (height - top - bottom);
      g.font = '11px system-ui, sans-serif';
      g.strokeStyle = '#3a4149';
      g.fillStyle = '#8d97a1';
      g.lineWidth = 1;
      const step = niceStep((hi - lo) / 4);
      g.textAlign = 'right';
      g.textBaseline = 'middle';
      for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
        g.beginPath(); g.moveTo(left, y(v)); g.lineTo(width - right, y(v)); g.stroke();
        g.fillText(`${+v.toFixed(6)} %`, left - 6, y(v));
      }
      g.textAlign = 'center';
      g.textBaseline = 'top';
      const tstep = niceStep((t1 - t0) / 8 || 1);
      for (let t = Math.ceil(t0 / tstep) * tstep; t <= t1 + 1e-9; t += tstep) g.fillText(`${+t.toFixed(3)} s`, x(t), height - bottom + 5);
      g.strokeStyle = '#6b747d';
      g.beginPath(); g.moveTo(left, y(0)); g.lineTo(width - right, y(0)); g.stroke();
      const line = (values, style, widthPx) => {
        g.strokeStyle = style; g.lineWidth = widthPx;
        g.beginPath();
        values.forEach((v, f) => (f ? g.lineTo(x(clip.times[f]), y(v)) : g.moveTo(x(clip.times[f]), y(v))));
        g.stroke();
      };
      line(lbsSeries, '#f0883e', 2);
      line(correctedSeries, '#3fb6a8', 2);
      if (measured) {
        g.fillStyle = '#e6edf3';
        for (let f = 0; f < measured.length; ++f)
          if (measured[f] !== undefined) g.fillRect(x(clip.times[f]) - 1, y(100 * measured[f]) - 1, 2, 2);
      }
      const px = x(state.time);
      g.strokeStyle = '#e6edf3'; g.lineWidth = 1;
      g.beginPath(); g.moveTo(px, top - 4); g.lineTo(px, height - bottom); g.stroke();
      const f = state.frame;
      g.textAlign = 'left';
      g.textBaseline = 'top';
      const curveControls = $('curve-controls');
      const parts = [['change from V0:', '#8d97a1'],
                     [`plain LBS ${lbsSeries[f] >= 0 ? '+' : ''}${lbsSeries[f].toFixed(3)} %`, '#f0883e'],
                     [`corrected ${correctedSeries[f] >= 0 ? '+' : ''}${correctedSeries[f].toFixed(6)} %`, '#3fb6a8']];
      if (measured) parts.push(['dots: corrected as drawn here', '#e6edf3']);
      let tx = curveControls.offsetLeft + curveControls.offsetWidth + 10;
      for (const [text, style] of parts) {
        g.fillStyle = style;
        g.fillText(text, tx, 5);
        tx += g.measureText(text).width + 14;
      }
    }
    function niceStep(raw) {
      if (!(raw > 0)) return 1;
      const p = Math.pow(10, Math.floor(Math.log10(raw)));
      const m = raw / p;
      return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
    }
    function seekOnCurve(event) {
      const clip = data.clips[state.clip];
      if (!clip) return;
      const rect = curve.getBoundingClientRect();
      const left = 58, right = 14;
      const u = (event.clientX - rect.left - left) / Math.max(rect.width - left - right, 1);
      const t0 = clip.times[0], t1 = clip.times[clip.times.length - 1];
      setPlaying(false);
      setFrame(nearestFrame(clip, t0 + Math.min(Math.max(u, 0), 1) * (t1 - t0)));
    }

    // --- the report's figures ---
    function fillReport() {
      const report = data.report;
      const settings = report.settings || {};
      const facts = [['input', data.input], ['baked glTF', data.gltf], ['method', settings.method],
                     ['fps', settings.fps], ['rest volume', settings.rest]];
      if (data.clips.length && data.clips[0].rest.length) facts.push(['V0', `${data.clips[0].rest[0].toPrecision(6)} (world units³)`]);
      if (report.morph_targets)
        for (const m of report.morph_targets.meshes)
          facts.push([`morph targets, mesh ${m.mesh}`, `${m.targets}, max error ${m.max_error.toExponential(2)} of the diagonal` +
                      (m.met_tolerance ? '' : ' (tolerance not met)')]);
      $('facts').innerHTML = facts.map(([k, v]) => `<dt>${escapeHtml(k)}</dt><dd>${escapeHtml(String(v))}</dd>`).join('');
      const pct = (r) => `${r >= 1 ? '+' : ''}${(100 * (r - 1)).toFixed(1)}`;
      const rows = (report.clips || []).map((c, i) => {
        const measured = state.results ? state.results.perClip[i] : null;
        return `<tr class="clip" data-clip="${i}"><td title="${escapeHtml(c.name)}">${escapeHtml(shortName(c.name))}</td><td>${c.frames}</td>
          <td>${pct(c.lbs_volume_ratio_min)} / ${pct(c.lbs_volume_ratio_max)}</td>
          <td>${c.max_volume_error.toExponential(1)}</td>
          <td>${measured && measured.maxVolumeError !== null ? measured.maxVolumeError.toExponential(1) : '&hellip;'}</td>
          <td>${c.max_displacement.toPrecision(3)}</td></tr>`;
      });
      $('clips').innerHTML = `<tr><th>clip</th><th>frames</th><th title="smallest / largest change of the volume under plain LBS">LBS %</th><th title="max |V/V0 − 1| after correction, in double precision (report.json)">error</th>
        <th title="max |V/V0 − 1| of the corrected mesh as three.js draws it (float32 morph targets and skinning)">as drawn</th>
        <th title="largest vertex displacement (world units)">max disp.</th></tr>` + rows.join('');
      for (const row of document.querySelectorAll('tr.clip')) {
        row.addEventListener('click', () => setClip(Number(row.dataset.clip)));
        row.classList.toggle('current', Number(row.dataset.clip) === state.clip);
      }
      $('regions').innerHTML = data.regions.map((r, g) =>
        `<li><span class="swatch" style="display:inline-block;width:10px;height:10px;border-radius:2px;background:${regionColour(g)}"></span>
         ${escapeHtml(r.name)}${r.corrected ? '' : ' <span class="warn">(not corrected)</span>'}</li>`).join('') || '<li>none: nothing corrected</li>';
      const notes = [];
      for (const u of report.uncorrected_components || []) notes.push(`part ${u.part} component ${u.component} (${u.faces} faces): ${u.reason}`);
      for (const w of report.warnings || []) notes.push(w);
      if (externalImages.size)
        notes.push(`${externalImages.size} image(s) the glTF keeps in files of their own (${[...externalImages].slice(0, 3).join(', ')}` +
                   `${externalImages.size > 3 ? ', …' : ''}) are not shown: a page opened from disk cannot read them`);
      $('notes').innerHTML = notes.length ? '<h2>Notes</h2><ul>' + notes.map((n) => `<li class="warn">${escapeHtml(n)}</li>`).join('') + '</ul>' : '';
    }

    // --- the zone frames' toggle and legend (only when a zone is shape-controlled) ---
    function addFramesToggle() {
      if (!frames.zones.length) return;
      const label = document.createElement('label');
      label.title = 'draw each shape-controlled zone\'s articulation frame and profile g(s) on the creature (#frames=1)';
      label.innerHTML = '<input type="checkbox" id="frames" style="vertical-align:-2px"> zone frames';
      $('layout').parentElement.after(label);
      $('frames').addEventListener('change', (e) => setFrames(e.target.checked));
      const legend = document.createElement('div');
      legend.id = 'frames-legend';
      legend.style.cssText = 'position:absolute;left:12px;top:44px;background:rgba(20,23,27,0.82);padding:6px 9px;' +
                             'border-radius:6px;max-width:45%;font-size:11.5px;display:none';
      const swatch = (c) => `<span class="swatch" style="display:inline-block;width:11px;height:11px;border-radius:2px;margin-right:5px;vertical-align:-1px;background:${c}"></span>`;
      const presets = new Map();
      for (const {frame: f} of frames.zones) {
        const key = `${escapeHtml(f.preset)} &mu; = (${f.shares.map((m) => +m.toFixed(3)).join(', ')})`;
        presets.set(key, (presets.get(key) || 0) + 1);
      }
      legend.innerHTML = `<div>zone frames at the joints (longer arrow: larger share &mu;)</div><div>` +
        axisNames.map((n, k) => `<span style="margin-right:10px;white-space:nowrap">${swatch(axisColours[k])}${n}</span>`).join('<br>') +
        `</div><div>${swatch(profileColour)}profile g(s) over ${swatch(boneColour)}the bone, raised along a2</div>` +
        `<div style="color:var(--dim)">s: 0 mid parent bone, 0.5 joint, 1 mid child bone</div>` +
        [...presets].map(([key, n]) => `<div>${key}: ${n} zone${n > 1 ? 's' : ''}</div>`).join('');
      view.append(legend);
    }
    function setFrames(on) {
      state.frames = on && frames.zones.length > 0;
      frames.group.visible = state.frames;
      if ($('frames')) $('frames').checked = state.frames;
      if ($('frames-legend')) $('frames-legend').style.display = state.frames ? '' : 'none';
      requestRender();
    }

    // --- measure every baked frame of every clip, then publish ---
    // V0 of the whole creature: its bind volume (world units) with --rest bind, else the sum of the
    // regions' targets in the report (the same whenever the regions add up to the whole).
    const bindVolume = data.parts.reduce((sum, part) => sum + part.bindVolume, 0);
    const restVolume = (clip, f) => ((data.report.settings || {}).rest === 'bind' ? bindVolume : clip.rest[f]);

    async function measureAll() {
      state.measuring = true;
      const {lbs, corrected} = probe;
      const started = performance.now();
      const perClip = [];
      let frames = 0, maxError = 0, maxLbsChange = 0, maxLbsMismatch = 0, measurable = 0;
      let slice = performance.now();
      for (let c = 0; c < data.clips.length; ++c) {
        const clip = data.clips[c];
        const result = {name: clip.name, frames: clip.times.length, maxVolumeError: null, maxLbsVolumeChange: null};
        state.measured[c] = [];
        for (let f = 0; f < clip.times.length; ++f) {
          corrected.pose(c, clip.times[f]);
          lbs.pose(c, clip.times[f]);
          const v0 = restVolume(clip, f);
          if (v0) {
            const change = corrected.volume() / v0 - 1;
            for (const part of corrected.parts)
              for (let i = 0; i < part.points.length; i += 3)
                extent.expandByPoint(corrected.vertex.set(part.points[i], part.points[i + 1], part.points[i + 2]));
            const error = Math.abs(change);
            const lbsVolume = lbs.volume();
            const lbsChange = Math.abs(lbsVolume / v0 - 1);
            state.measured[c][f] = change;
            result.maxVolumeError = Math.max(result.maxVolumeError || 0, error);
            result.maxLbsVolumeChange = Math.max(result.maxLbsVolumeChange || 0, lbsChange);
            maxError = Math.max(maxError, error);
            maxLbsChange = Math.max(maxLbsChange, lbsChange);
            if (clip.lbs[f]) maxLbsMismatch = Math.max(maxLbsMismatch, Math.abs(lbsVolume / clip.lbs[f] - 1));
            ++measurable;
          }
          ++frames;
          if (performance.now() - slice > 30) {
            if (c === state.clip) drawCurve();
            $('progress').textContent = `measuring the volume as drawn: clip ${c + 1} / ${data.clips.length}, frame ${f + 1} / ${clip.times.length}`;
            await new Promise((resolve) => setTimeout(resolve, 0));
            slice = performance.now();
          }
        }
        perClip.push(result);
      }
      state.measuring = false;
      $('progress').textContent = '';
      fitTo(extent);
      layout();
      if (!state.userMoved) frameCamera();
      if (state.colour !== 'material') drawLegend();
      state.results = {
        clips: data.clips.length,
        frames,
        maxVolumeError: measurable ? maxError : null,
        maxLbsVolumeChange: measurable ? maxLbsChange : null,
        maxLbsMismatch: measurable ? maxLbsMismatch : null,
        perClip,
        webgl: !!renderer,
        three: window.VOLSKIN_THREE.version,
        seconds: +((performance.now() - started) / 1000).toFixed(3),
      };
      if (!measurable) state.results.note = 'no corrected region: there is no volume to measure';
      else if (maxLbsMismatch > 1e-4)
        state.results.note = "the report's region volumes do not add up to the volume of the whole creature as drawn";
      statusEl.textContent = JSON.stringify(state.results);
      $('measured').textContent = measurable
        ? `Every baked frame of the ${data.clips.length} clip(s), ${frames} frames, as three.js draws it: the corrected ` +
          `volume stays within ${maxError.toExponential(1)} of V0 (plain LBS: up to ${(100 * maxLbsChange).toFixed(2)} %).` +
          (state.results.note ? ` Note: ${state.results.note}.` : '')
        : state.results.note;
      fillReport();
    }

    // --- wiring ---
    $('asset').textContent = data.input;
    document.title = `volskin preview: ${data.input}`;
    $('clip').innerHTML = data.clips.map((c, i) =>
      `<option value="${i}" title="${escapeHtml(c.name)}">${escapeHtml(shortName(c.name))} (${c.times.length} frames)</option>`).join('');
    $('clip').addEventListener('change', (e) => setClip(Number(e.target.value)));
    $('timeline').addEventListener('input', (e) => { setPlaying(false); setFrame(Number(e.target.value)); });
    $('play').addEventListener('click', () => setPlaying(!state.playing));
    $('colour').addEventListener('change', (e) => { state.colour = e.target.value; applyColourMode(); });
    $('layout').addEventListener('change', (e) => { state.layout = e.target.value; layout(); frameCamera(); });
    $('swap').addEventListener('click', () => { state.showCorrected = !state.showCorrected; layout(); });
    addFramesToggle();
    const whole = (data.report.uncorrected_components || []).length ? 'all corrected regions' : 'the whole creature';
    $('curve-region').innerHTML = `<option value="-1">volume of ${whole}</option>` + (data.regions.length > 1
      ? data.regions.map((r, g) => `<option value="${g}">volume of region ${escapeHtml(r.name)}</option>`).join('') : '');
    $('curve-region').disabled = data.regions.length < 2;
    $('curve-region').addEventListener('change', (e) => { state.curveRegion = Number(e.target.value); drawCurve(); });
    curve.addEventListener('pointerdown', (e) => { seekOnCurve(e); curve.setPointerCapture(e.pointerId); });
    curve.addEventListener('pointermove', (e) => { if (e.buttons) seekOnCurve(e); });
    window.addEventListener('keydown', (e) => {
      if (e.target instanceof HTMLSelectElement) return;
      if (e.key === ' ') { setPlaying(!state.playing); e.preventDefault(); }
      else if (e.key === 'ArrowRight' || e.key === 'ArrowLeft') { setPlaying(false); setFrame(state.frame + (e.key === 'ArrowRight' ? 1 : -1)); e.preventDefault(); }
      else if (e.key === 't' || e.key === 'T') { state.showCorrected = !state.showCorrected; layout(); }
    });
    if (controls) {
      controls.addEventListener('change', requestRender);
      controls.addEventListener('start', () => { state.userMoved = true; });
    }
    new ResizeObserver(() => { resize(); if (!state.userMoved) frameCamera(); drawCurve(); }).observe(view);
    new ResizeObserver(drawCurve).observe(curve);

    $('message').textContent = '';
    fillReport();
    layout();
    resize();
    frameCamera();
    // The state asked for in the address (#clip=Run&frame=12|worst&colour=displacement&view=overlay&frames=1&paused), else
    // play the first clip; meanwhile every baked frame is measured.
    const hash = new URLSearchParams(location.hash.slice(1));
    state.bare = hash.get('labels') === '0';  // pictures: no copy labels, no swap button
    const clipByName = data.clips.findIndex((c) => c.name === hash.get('clip') || shortName(c.name) === hash.get('clip'));
    setClip(clipByName >= 0 ? clipByName : Math.min(Number(hash.get('clip')) || 0, Math.max(data.clips.length - 1, 0)));
    if (hash.get('frame') === 'worst') setFrame(worstFrame(data.clips[state.clip]));
    else if (hash.has('frame')) setFrame(Number(hash.get('frame')));
    if (['material', 'gamma', 'profile', 'region', 'displacement'].includes(hash.get('colour'))) {
      state.colour = hash.get('colour');
      $('colour').value = state.colour;
      applyColourMode();
    }
    if (['side', 'overlay'].includes(hash.get('view'))) {
      state.layout = hash.get('view');
      $('layout').value = state.layout;
      layout();
      frameCamera();
    }
    if (hash.get('camera') === 'top') {
      state.top = true;
      fitTo(box);
      layout();
      frameCamera();
    }
    if (hash.get('frames') === '1') setFrames(true);
    setPlaying(!hash.has('paused') && !hash.has('frame'));
    // For tests and scripts (tests/tools/seams_check.mjs): the page's own three.js, the two models on
    // screen and the two the measurements pose (probe.lbs, probe.corrected: pose(c, t),
    // position(part, r, out), volume(), parts), the camera and its controls.
    window.volskinPreview = {setClip, setFrame, setPlaying, state, THREE, probe, data, models: {lbs, corrected},
                             camera, controls, sun, requestRender,
                             setColour: (mode) => { state.colour = mode; $('colour').value = mode; applyColourMode(); },
                             // The zone frames as drawn on the corrected model (world space): region, preset, shares,
                             // joint (skin joint index), origin, axes [a0, a1, a2], jointWorld (the bone's world position), drawn;
                             // points relative to the model's holder, as position() gives them.
                             setFrames, zoneFrames: () => frames.update()};
    requestAnimationFrame(tick);
    await measureAll();
    drawCurve();

  }

  const state = {clip: 0, frame: 0, time: 0, playing: false, measuring: false, colour: 'material', layout: 'side',
                 showCorrected: true, curveRegion: -1, measured: [], results: null, frames: false};

  /** A clip's name without the "Armature|" that every clip name of the file starts with, if any. */
  function shortName(name) {
    const clips = window.VOLSKIN_PREVIEW.clips;
    const prefix = clips.length > 1 && name.includes('|') ? name.slice(0, name.indexOf('|') + 1) : '';
    return prefix && clips.every((c) => c.name.startsWith(prefix) && c.name.length > prefix.length) ? name.slice(prefix.length) : name;
  }

  function escapeHtml(text) {
    return String(text).replace(/[&<>"']/g, (c) => ({'&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;'}[c]));
  }

  main().catch((error) => {
    console.error(error);
    const message = error && error.message ? error.message : String(error);
    statusEl.textContent = JSON.stringify({error: message});
    $('message').textContent = 'volskin preview failed: ' + message;
  });
})();
