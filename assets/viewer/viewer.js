// relic report viewer: plays a restoration's retroanimation (.glb, inlined as base64) with
// three.js. Bundled with three.js by build.sh into viewer.min.js, which `relic report` embeds
// in index.html, so the page needs no network.
//
// The page calls RelicViewer.start({ canvas, glb, steps, secondsPerStep, label, slider, button })
// and reads document.body.dataset.viewer: "loading", then "drawn" once a frame with the bone has
// been drawn, or "error: …".
import {
  AmbientLight,
  AnimationMixer,
  Box3,
  Clock,
  Color,
  DirectionalLight,
  MeshLambertMaterial,
  PerspectiveCamera,
  Scene,
  SRGBColorSpace,
  Vector3,
  WebGLRenderer,
} from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

function decodeBase64(b64) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return bytes.buffer;
}

function fail(err) {
  document.body.dataset.viewer = 'error: ' + (err && err.message ? err.message : String(err));
  console.error('relic viewer:', err);
}

function start(opts) {
  document.body.dataset.viewer = 'loading';
  const canvas = opts.canvas;
  let renderer;
  try {
    renderer = new WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    fail(new Error('WebGL is not available in this browser (' + e.message + ')'));
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
  renderer.outputColorSpace = SRGBColorSpace;
  const scene = new Scene();
  scene.background = new Color(0xf4f1ea);
  scene.add(new AmbientLight(0xffffff, 1.2));
  const camera = new PerspectiveCamera(30, canvas.clientWidth / canvas.clientHeight, 0.0001, 1000);
  const key = new DirectionalLight(0xffffff, 2.0);
  camera.add(key);
  key.position.set(0.5, 1, 1);
  scene.add(camera);
  const controls = new OrbitControls(camera, canvas);
  const loader = new GLTFLoader();
  loader.parse(
    decodeBase64(opts.glb),
    '',
    (gltf) => {
      try {
        play(gltf);
      } catch (e) {
        fail(e);
      }
    },
    fail,
  );

  function play(gltf) {
    scene.add(gltf.scene);
    gltf.scene.traverse((o) => {
      if (!o.isMesh) return;
      // Shade the bone (the file is unlit so that colours stay exact in other viewers).
      const hasColors = !!o.geometry.attributes.color;
      if (!o.geometry.attributes.normal) o.geometry.computeVertexNormals();
      o.material = new MeshLambertMaterial({
        vertexColors: hasColors,
        color: hasColors ? 0xffffff : 0xe6dcc3,
      });
      o.frustumCulled = false;
    });
    gltf.scene.updateMatrixWorld(true);
    const box = new Box3().setFromObject(gltf.scene, true);
    if (box.isEmpty()) throw new Error('the retroanimation has no geometry');
    const center = box.getCenter(new Vector3());
    const radius = Math.max(box.getSize(new Vector3()).length() / 2, 1e-6);
    const distance = radius / Math.sin((camera.fov * Math.PI) / 360);
    camera.position.copy(center).add(new Vector3(0.35, 0.45, 1).normalize().multiplyScalar(distance * 1.1));
    camera.near = distance / 100;
    camera.far = distance * 100;
    camera.updateProjectionMatrix();
    controls.target.copy(center);
    controls.update();

    const mixer = new AnimationMixer(gltf.scene);
    let duration = 0;
    for (const clip of gltf.animations) {
      mixer.clipAction(clip).play();
      duration = Math.max(duration, clip.duration);
    }
    const steps = opts.steps || [];
    const perStep = opts.secondsPerStep || 1;
    // Hold the restored bone for a second at the end of every loop.
    const loop = duration + perStep;
    let t = 0;
    let playing = true;
    const clock = new Clock();
    if (opts.slider) {
      opts.slider.max = String(duration);
      opts.slider.step = String(duration / 1000 || 0.001);
      opts.slider.addEventListener('input', () => {
        playing = false;
        t = Number(opts.slider.value);
        if (opts.button) opts.button.textContent = 'play';
      });
    }
    if (opts.button) {
      opts.button.addEventListener('click', () => {
        playing = !playing;
        opts.button.textContent = playing ? 'pause' : 'play';
      });
    }
    let drawn = false;
    function frame() {
      const dt = clock.getDelta();
      if (playing) t = (t + dt) % loop;
      const shown = Math.min(t, duration);
      mixer.setTime(shown);
      if (opts.slider && playing) opts.slider.value = String(shown);
      if (opts.label && steps.length) {
        const k = Math.min(steps.length - 1, Math.max(0, Math.round(shown / perStep)));
        opts.label.textContent = 'step ' + k + ': ' + steps[k];
      }
      controls.update();
      renderer.render(scene, camera);
      if (!drawn) {
        drawn = true;
        document.body.dataset.viewer = 'drawn';
      }
      requestAnimationFrame(frame);
    }
    requestAnimationFrame(frame);
  }
}

window.RelicViewer = { start };
