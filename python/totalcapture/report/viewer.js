// The run report's 3D viewer: plays each person's animated GLB (three.js GLTFLoader, skinned on the
// GPU) with a time slider. Data comes from the page: window.TC_VIEWER = {fps, frames, people:
// [{name, glb}]} with frames the run's frame ids and glb base64. Sets document.body.dataset
// .viewerReady = "1" once every person is loaded and drawn, and .viewerFrame to the frame shown.
(function () {
  "use strict";
  var data = window.TC_VIEWER;
  var canvas = document.getElementById("tc-canvas");
  var slider = document.getElementById("tc-slider");
  var label = document.getElementById("tc-frame");
  var play = document.getElementById("tc-play");
  var renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(1);
  renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
  renderer.outputEncoding = THREE.sRGBEncoding;
  var scene = new THREE.Scene();
  scene.background = new THREE.Color(0xe8ebef);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8d8d, 0.9));
  var sun = new THREE.DirectionalLight(0xffffff, 0.8);
  sun.position.set(2, 4, 3);
  scene.add(sun);
  var camera = new THREE.PerspectiveCamera(40, canvas.clientWidth / canvas.clientHeight, 0.05, 100);
  var controls = new THREE.OrbitControls(camera, canvas);
  var mixers = [], actions = [], roots = [], scenes = [], loaded = 0;
  var first = data.frames[0];

  function decode(b64) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return bytes.buffer;
  }

  function render() { renderer.render(scene, camera); }

  function showFrame(index) {
    var frame = data.frames[index], t = (frame - first) / data.fps;
    // Set each clip's time directly: a clip that played to its end is paused, and mixer.setTime
    // would leave it there.
    actions.forEach(function (a) { a.paused = false; a.enabled = true; a.time = t; });
    mixers.forEach(function (m) { m.update(0); });
    label.textContent = "frame " + frame + " (" + t.toFixed(2) + " s)";
    document.body.dataset.viewerFrame = String(frame);
    render();
  }

  function frameCamera() {
    // Face the first person at the first frame, whatever the capture's world axes are: their
    // root joint's up (+Y at rest) is the camera's up, the view comes from in front (+Z at rest),
    // and the grid lies under their feet.
    var root = roots[0], target = new THREE.Vector3(), turn = new THREE.Quaternion();
    root.getWorldPosition(target);
    root.getWorldQuaternion(turn);
    var up = new THREE.Vector3(0, 1, 0).applyQuaternion(turn);
    var front = new THREE.Vector3(0, 0, 1).applyQuaternion(turn);
    var side = new THREE.Vector3().crossVectors(up, front);
    var floor = Infinity;
    ["foot_l", "foot_r", "ball_l", "ball_r"].forEach(function (name) {
      var bone = scenes[0].getObjectByName(name), p = new THREE.Vector3();
      if (bone) { bone.getWorldPosition(p); floor = Math.min(floor, p.sub(target).dot(up) - 0.03); }
    });
    if (!isFinite(floor)) floor = -0.95;
    var grid = new THREE.GridHelper(10, 20, 0x888888, 0xcccccc);
    grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up);
    grid.position.copy(target).addScaledVector(up, floor);
    scene.add(grid);
    controls.target.copy(target);
    camera.up.copy(up);
    camera.position.copy(target).addScaledVector(front, 3.4).addScaledVector(up, 0.6).addScaledVector(side, 0.8);
    camera.lookAt(target);
    controls.update();
  }

  function onLoaded(gltf) {
    gltf.scene.traverse(function (o) { if (o.isMesh) o.frustumCulled = false; });
    scene.add(gltf.scene);
    var mixer = new THREE.AnimationMixer(gltf.scene);
    if (gltf.animations.length) {
      // Play once and hold the last key: a repeating clip would wrap its last frame back to the first.
      var action = mixer.clipAction(gltf.animations[0]);
      action.setLoop(THREE.LoopOnce, 1);
      action.clampWhenFinished = true;
      action.play();
      actions.push(action);
    }
    mixers.push(mixer);
    roots.push(gltf.scene.getObjectByName(data.root_joint) || gltf.scene);
    scenes.push(gltf.scene);
    loaded += 1;
    if (loaded === data.people.length) {
      showFrame(0);                       // pose everyone at the first frame, then aim the camera
      scene.updateMatrixWorld(true);
      frameCamera();
      render();
      document.body.dataset.viewerReady = "1";
    }
  }

  var loader = new THREE.GLTFLoader();
  data.people.forEach(function (p) {
    loader.parse(decode(p.glb), "", onLoaded, function (err) { console.error("viewer: " + p.name + ": " + err); });
  });

  slider.max = String(data.frames.length - 1);
  slider.addEventListener("input", function () { showFrame(parseInt(slider.value, 10)); });
  controls.addEventListener("change", render);

  var playing = false, startClock = 0, startIndex = 0;
  function tick(now) {
    if (!playing) return;
    var index = startIndex + Math.floor((now - startClock) / 1000 * data.fps);
    if (index >= data.frames.length) { index = data.frames.length - 1; playing = false; play.textContent = "play"; }
    slider.value = String(index);
    showFrame(index);
    if (playing) requestAnimationFrame(tick);
  }
  play.addEventListener("click", function () {
    playing = !playing;
    play.textContent = playing ? "pause" : "play";
    if (playing) {
      startIndex = parseInt(slider.value, 10) >= data.frames.length - 1 ? 0 : parseInt(slider.value, 10);
      startClock = performance.now();
      requestAnimationFrame(tick);
    }
  });
})();
