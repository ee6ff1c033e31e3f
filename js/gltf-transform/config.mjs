// glTF-Transform CLI configuration: every extension the CLI knows plus EXT_spectral_animation.
//   npx gltf-transform --config js/gltf-transform/config.mjs <command> in.glb out.glb
import { ALL_EXTENSIONS } from "@gltf-transform/extensions";
import { EXTSpectralAnimation } from "./index.mjs";

export default { extensions: [...ALL_EXTENSIONS, EXTSpectralAnimation] };
