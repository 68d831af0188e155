// The three.js side of an avatar that every rig shares (avatarRig.js for glTF, vrmRig.js for VRM):
// describing a loaded scene to the avatar binding (avatarBinding.js), measuring its nodes, and
// framing a camera on the face. Internal: not part of the public API.
import { Box3, Euler, Matrix4, Quaternion, Vector3 } from 'three';

const DEG = Math.PI / 180;
const _q = new Quaternion();
const _euler = new Euler(0, 0, 0, 'YXZ');

/**
 * The head rotation a rig applies for `pose`, in the rig root's frame (the avatar facing +z), into
 * `out`: the pose's quaternion (or its yawPitchRoll), reflected in the x = 0 plane in mirror mode
 * ((x, y, z, w) -> (x, -y, -z, w): yaw and roll negate). Allocates nothing.
 * @param {{ quaternion?: ArrayLike<number>|null, yawPitchRoll?: ArrayLike<number>, ok?: boolean }|null|undefined} pose
 * @param {boolean} mirror
 * @param {Quaternion} out
 * @returns {boolean} false: the rest pose (no pose, `ok === false`, or a degenerate quaternion)
 */
export function poseQuaternion(pose, mirror, out) {
  if (!pose || pose.ok === false) return false;
  let x, y, z, w;
  const q = pose.quaternion;
  if (q) {
    x = q[0]; y = q[1]; z = q[2]; w = q[3];
  } else if (pose.yawPitchRoll) {
    const a = pose.yawPitchRoll;
    _q.setFromEuler(_euler.set(-a[1] * DEG, a[0] * DEG, a[2] * DEG, 'YXZ'));
    x = _q.x; y = _q.y; z = _q.z; w = _q.w;
  } else {
    return false;
  }
  if (mirror) { y = -y; z = -z; }
  const len = Math.hypot(x, y, z, w);
  if (!(len > 1e-6)) return false;
  out.set(x / len, y / len, z / len, w / len);
  return true;
}

/**
 * Points a camera at a rig's face, front-on (along the rig root's +z): AvatarRig.frame's maths.
 * @param {import('three').PerspectiveCamera|import('three').OrthographicCamera} camera
 * @param {{ object3d: import('three').Object3D, headBox: Box3, faceBox: Box3 }} rig
 * @param {{ fill?: number, box?: 'portrait'|'face'|'head' }} [options]
 */
export function frameCamera(camera, rig, { fill = 0.85, box: which = 'portrait' } = {}) {
  rig.object3d.updateWorldMatrix(true, false);
  const world = rig.object3d.matrixWorld;
  const local = which === 'head' ? rig.headBox.clone() : rig.faceBox.clone();
  if (which === 'portrait') local.max.y = Math.max(local.max.y, rig.headBox.max.y);
  const box = local.applyMatrix4(world);
  const center = box.getCenter(new Vector3()), size = box.getSize(new Vector3());
  const forward = new Vector3(0, 0, 1).transformDirection(world);
  const up = new Vector3(0, 1, 0).transformDirection(world);
  const aspect = camera.isPerspectiveCamera ? camera.aspect : (camera.right - camera.left) / (camera.top - camera.bottom);
  const height = Math.max(size.y, size.x / aspect) / fill;
  const headSize = rig.headBox.getSize(new Vector3()).multiplyScalar(rig.object3d.getWorldScale(new Vector3()).x);
  const extent = Math.max(size.x, size.y, size.z, headSize.x, headSize.y, headSize.z);
  let dist;
  if (camera.isPerspectiveCamera) {
    dist = height / 2 / Math.tan((camera.fov * DEG) / 2) + size.z / 2;
  } else {
    dist = extent * 2;
    const cx = (camera.left + camera.right) / 2, cy = (camera.top + camera.bottom) / 2;
    camera.top = cy + height / 2; camera.bottom = cy - height / 2;
    camera.left = cx - (height * aspect) / 2; camera.right = cx + (height * aspect) / 2;
    camera.zoom = 1;
  }
  camera.position.copy(center).addScaledVector(forward, dist);
  camera.up.copy(up);
  camera.lookAt(center);
  camera.near = Math.max(dist - extent * 2, dist / 100);
  camera.far = dist + extent * 2;
  camera.updateProjectionMatrix();
  camera.updateMatrixWorld();
  return camera;
}

/**
 * The box, in the coordinates of `object3d`, of the rest vertices that these morph targets move (by
 * more than a tenth of each target's largest displacement): where the face is. Null when empty.
 * @param {import('three').Object3D} object3d
 * @param {{ mesh: import('three').Mesh, target: number }[]} targets
 * @returns {Box3|null}
 */
export function movedVertexBox(object3d, targets) {
  const box = new Box3(), v = new Vector3(), toRoot = new Matrix4();
  object3d.updateMatrixWorld(true);
  const rootInv = object3d.matrixWorld.clone().invert();
  for (const b of targets) {
    const geo = b.mesh.geometry, pos = geo.getAttribute('position'), t = geo.morphAttributes.position?.[b.target];
    if (!t) continue;
    toRoot.multiplyMatrices(rootInv, b.mesh.matrixWorld);
    let max2 = 0;
    for (let i = 0; i < t.count; i++) max2 = Math.max(max2, v.fromBufferAttribute(t, i).lengthSq());
    for (let i = 0; i < t.count; i++) {
      if (geo.morphTargetsRelative && v.fromBufferAttribute(t, i).lengthSq() <= max2 * 0.01) continue;
      box.expandByPoint(v.fromBufferAttribute(pos, i).applyMatrix4(toRoot));
    }
  }
  return box.isEmpty() ? null : box;
}

// Whether a morph target moves any vertex (empty targets are reported as missing, not bound).
export function targetMoves(geometry, index) {
  const attr = geometry.morphAttributes?.position?.[index];
  if (!attr) return false;
  if (attr.isInterleavedBufferAttribute) {
    for (let i = 0; i < attr.count; i++) if (attr.getX(i) !== 0 || attr.getY(i) !== 0 || attr.getZ(i) !== 0) return true;
    return false;
  }
  const a = attr.array;
  if (!geometry.morphTargetsRelative) return true; // absolute targets: assume they differ
  for (let i = 0; i < a.length; i++) if (a[i] !== 0) return true;
  return false;
}

// The scene as the binding reads it (an AvatarDescription of avatarBinding.js), with the three.js
// objects by node index and the meshes by morph-set index.
export function describeScene(root) {
  const objects = [], nodes = [], meshes = [], morphSets = [];
  const visit = (o, parent) => {
    const index = objects.push(o) - 1;
    nodes.push({ name: o.name, parent, mesh: !!o.isMesh, skinned: !!o.isSkinnedMesh, joint: !!o.isBone });
    const dict = o.isMesh && o.morphTargetInfluences?.length ? o.morphTargetDictionary : null;
    if (dict) {
      const names = [];
      for (const name of Object.keys(dict)) names[dict[name]] = name;
      meshes.push(o);
      morphSets.push({ names, moves: (target) => targetMoves(o.geometry, target) });
    }
    for (const c of o.children) visit(c, index);
  };
  for (const c of root.children) visit(c, -1);
  return { objects, meshes, description: { nodes, morphSets } };
}

// The binding's `measure`: a node's origin and the head's box at rest, in the coordinates of
// `object3d` (at identity while binding). A bone's box holds the vertices that it or a bone below it
// moves most; any other node's, its meshes.
export function measureNode(node, skinnedMeshes) {
  const box = new Box3();
  if (node.isBone) {
    const bones = new Set();
    node.traverse((o) => bones.add(o));
    for (const mesh of skinnedMeshes) expandBySkinnedVertices(box, mesh, bones);
  } else {
    node.traverse((o) => { if (o.isMesh) box.expandByObject(o, true); });
  }
  return { origin: new Vector3().setFromMatrixPosition(node.matrixWorld).toArray(), box: { min: box.min.toArray(), max: box.max.toArray() } };
}

// Expands `box` by the rest positions of the vertices whose strongest joint is in `bones`.
function expandBySkinnedVertices(box, mesh, bones) {
  const pos = mesh.geometry.getAttribute('position');
  const idx = mesh.geometry.getAttribute('skinIndex'), wt = mesh.geometry.getAttribute('skinWeight');
  if (!pos || !idx || !wt) return;
  const joints = mesh.skeleton.bones.map((b) => bones.has(b));
  const v = new Vector3();
  for (let i = 0; i < pos.count; i++) {
    let best = 0, bestW = -1;
    for (let c = 0; c < 4; c++) { const w = wt.getComponent(i, c); if (w > bestW) { bestW = w; best = idx.getComponent(i, c); } }
    if (!joints[best]) continue;
    box.expandByPoint(v.fromBufferAttribute(pos, i).applyMatrix4(mesh.matrixWorld));
  }
}
