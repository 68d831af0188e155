// How an exported glTF is packed. 'none' (the default): core glTF 2.0 only, no required extension,
// so Blender, assimp, UniVRM and engines without meshopt or quantisation support open it: meshopt
// buffers are written plain, quantised attributes are written as floats, and morph targets (each
// moves a few hundred of the thousands of vertices) as sparse accessors, which is how the plain
// form stays small. 'meshopt': EXT_meshopt_compression + KHR_mesh_quantization (three.js with
// MeshoptDecoder, Babylon.js; several times smaller), on request.
//
//   packGltf(doc, 'none' | 'meshopt');   // before io.writeBinary(doc) (an io with the meshopt encoder)
import { Accessor, MathUtils } from '@gltf-transform/core';
import { EXTMeshoptCompression, KHRMeshQuantization } from '@gltf-transform/extensions';
import { AumotionError } from './aumotionError.js';

/** The packing names the exporter, the CLI (`--compress`) and the page accept. */
export const COMPRESSION = /** @type {const} */ (['none', 'meshopt']);

const MESHOPT = 'EXT_meshopt_compression';
const QUANTIZATION = 'KHR_mesh_quantization';
// Core glTF allows only floats for these attributes (and for any morph target attribute).
const FLOAT_ONLY = new Set(['POSITION', 'NORMAL', 'TANGENT']);

/** Throws (code BAD_OPTION) unless `compress` is one of COMPRESSION: before any work is done. */
export function checkCompression(compress) {
  if (!COMPRESSION.includes(compress)) {
    throw new AumotionError('BAD_OPTION', `compress must be one of ${COMPRESSION.join(', ')} (got ${compress})`);
  }
}

/**
 * @param {import('@gltf-transform/core').Document} doc
 * @param {'none'|'meshopt'} compress
 */
export function packGltf(doc, compress = 'none') {
  checkCompression(compress);
  const root = doc.getRoot();
  const used = (name) => root.listExtensionsUsed().find((e) => e.extensionName === name);
  if (compress === 'meshopt') {
    // an avatar that came compressed keeps its own (quantised) encoding; another is compressed
    // with meshopt's filters (no quantisation pass over its geometry), which store normals as int8
    // and so need KHR_mesh_quantization
    if (!used(MESHOPT)) {
      doc.createExtension(EXTMeshoptCompression).setRequired(true).setEncoderOptions({ method: EXTMeshoptCompression.EncoderMethod.FILTER });
      if (!used(QUANTIZATION)) doc.createExtension(KHRMeshQuantization).setRequired(true);
    }
    return;
  }
  used(MESHOPT)?.dispose();
  dequantize(doc);
  used(QUANTIZATION)?.dispose();
}

/** Integer (quantised) attributes that core glTF requires as floats, and every target attribute, to floats; targets sparse. */
function dequantize(doc) {
  const done = new Set();
  const toFloat = (accessor) => {
    if (done.has(accessor)) return;
    done.add(accessor);
    const type = accessor.getComponentType();
    if (type !== Accessor.ComponentType.FLOAT) {
      // The whole array at once, as getElement() would denormalise each element (~30x faster: this was
      // a quarter of an export's time on the default avatar).
      const array = accessor.getArray(), out = new Float32Array(array.length);
      if (accessor.getNormalized()) for (let i = 0; i < array.length; i++) out[i] = MathUtils.decodeNormalizedInt(array[i], type);
      else out.set(array);
      accessor.setArray(out).setNormalized(false);
    }
  };
  for (const mesh of doc.getRoot().listMeshes()) {
    for (const prim of mesh.listPrimitives()) {
      for (const semantic of prim.listSemantics()) if (FLOAT_ONLY.has(semantic)) toFloat(prim.getAttribute(semantic));
      for (const target of prim.listTargets()) {
        for (const semantic of target.listSemantics()) {
          const a = target.getAttribute(semantic);
          toFloat(a);
          a.setSparse(true);
        }
      }
    }
  }
}
