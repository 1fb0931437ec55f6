# Renders one matched scene with Blender Cycles, for `rt-reference bench --peer cycles`.
#
#   blender -b --factory-startup -P cycles_scene.py -- SPEC.json
#
# SPEC.json (written by rt-reference/bench_cycles.cpp) holds everything already in world space and
# in our conventions, so that this script converts nothing it could get wrong: the transformed
# mesh (raw float32 / uint32 files), the camera's world matrix, the linear texture as EXR, the
# environment's lookup rotation (a 3x3 matrix from our direction to Cycles' equirect direction),
# the lights in Cycles' units. Blender's world stays in our axes (y up); only the environment
# lookup knows Blender's z-up equirect convention. It writes the linear EXR and a JSON with the
# seconds of bpy.ops.render.render (scene sync, BVH, textures, world map and the samples).
import json
import math
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Vector


def read_array(path, dtype, width):
    return np.fromfile(path, dtype=dtype).reshape(-1, width)


def build_mesh(spec):
    pos = read_array(spec["positions"], np.float32, 3)
    nrm = read_array(spec["normals"], np.float32, 3)
    tri = read_array(spec["triangles"], np.uint32, 3)
    me = bpy.data.meshes.new("liver")
    me.vertices.add(len(pos))
    me.vertices.foreach_set("co", pos.ravel())
    me.loops.add(tri.size)
    me.loops.foreach_set("vertex_index", tri.ravel().astype(np.int32))
    me.polygons.add(len(tri))
    me.polygons.foreach_set("loop_start", np.arange(0, tri.size, 3, dtype=np.int32))
    me.polygons.foreach_set("loop_total", np.full(len(tri), 3, dtype=np.int32))
    me.polygons.foreach_set("use_smooth", np.ones(len(tri), dtype=bool))
    if spec.get("uvs"):
        uv = read_array(spec["uvs"], np.float32, 2)
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", uv[tri.ravel()].ravel())
    me.update()
    me.validate()
    # Our shading normals, exactly: custom split normals (Cycles reads them with auto smooth on).
    me.use_auto_smooth = True
    me.auto_smooth_angle = math.pi
    me.normals_split_custom_set_from_vertices([tuple(n) for n in nrm])
    obj = bpy.data.objects.new("liver", me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def texture_node(nt, spec):
    if not spec.get("texture"):
        return None
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.load(spec["texture"])
    tex.image.colorspace_settings.name = "Linear"  # already linear (written by the bench)
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"  # ours wraps the UV and then clamps at the texture's edges
    return tex


def principled_coat(nt, spec):
    # Principled v1 has no dielectric coat over a diffuse base, so the GGX coat becomes its
    # specular layer: F0 = 0.08 Specular gives the same exact dielectric Fresnel F(v.h) at our IOR.
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.distribution = "GGX"
    f0 = ((spec["ior"] - 1.0) / (spec["ior"] + 1.0)) ** 2
    bsdf.inputs["Specular"].default_value = f0 / 0.08
    bsdf.inputs["Specular Tint"].default_value = 0.0
    bsdf.inputs["Roughness"].default_value = math.sqrt(spec["alpha"])  # Blender squares it
    for name in ("Metallic", "Subsurface", "Sheen", "Clearcoat", "Transmission", "Anisotropic"):
        bsdf.inputs[name].default_value = 0.0
    return bsdf


def layered_coat(nt, spec, base):
    # Closer than Principled alone: its specular layer (base colour black, so no Disney diffuse)
    # plus a Lambert base weighted by (1 - F(n.v)) T, with T our coat's hemispherical mean
    # transmission (1 - F(n.l) averaged over the cosine lobe).
    spec_layer = principled_coat(nt, spec)
    spec_layer.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    fresnel = nt.nodes.new("ShaderNodeFresnel")
    fresnel.inputs["IOR"].default_value = spec["ior"]
    weight = nt.nodes.new("ShaderNodeMath")
    weight.operation = "MULTIPLY_ADD"  # T - T F = (1 - F) T
    weight.inputs[1].default_value = -spec["transmission_mean"]
    weight.inputs[2].default_value = spec["transmission_mean"]
    nt.links.new(fresnel.outputs["Fac"], weight.inputs[0])
    scaled = nt.nodes.new("ShaderNodeVectorMath")
    scaled.operation = "SCALE"
    nt.links.new(base, scaled.inputs[0])
    nt.links.new(weight.outputs["Value"], scaled.inputs["Scale"])
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Roughness"].default_value = 0.0
    nt.links.new(scaled.outputs["Vector"], diffuse.inputs["Color"])
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(spec_layer.outputs["BSDF"], add.inputs[0])
    nt.links.new(diffuse.outputs["BSDF"], add.inputs[1])
    return add


def build_material(obj, spec):
    mat = bpy.data.materials.new("tissue")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    tex = texture_node(nt, spec)
    rgb = nt.nodes.new("ShaderNodeRGB")  # the base colour, or the texture's
    rgb.outputs[0].default_value = tuple(spec["base_color"]) + (1.0,)
    base = tex.outputs["Color"] if tex else rgb.outputs[0]
    if spec["lambertian"]:
        shader = nt.nodes.new("ShaderNodeBsdfDiffuse")
        shader.inputs["Roughness"].default_value = 0.0  # Lambert (non-zero is Oren-Nayar)
        nt.links.new(base, shader.inputs["Color"])
    elif spec["coat"] == "layered":
        shader = layered_coat(nt, spec, base)
    else:  # Principled alone: its Disney diffuse is not darkened by the specular layer
        shader = principled_coat(nt, spec)
        nt.links.new(base, shader.inputs["Base Color"])
    nt.links.new(shader.outputs[0], out.inputs["Surface"])
    obj.data.materials.append(mat)


def build_world(spec):
    world = bpy.data.worlds.new("environment")
    world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Strength"].default_value = spec["intensity"]
    if spec["kind"] == "constant":
        bg.inputs["Color"].default_value = tuple(spec["color"]) + (1.0,)
    else:
        env = nt.nodes.new("ShaderNodeTexEnvironment")
        env.image = bpy.data.images.load(spec["image"])
        env.image.colorspace_settings.name = "Linear"
        env.interpolation = "Linear"
        env.projection = "EQUIRECTANGULAR"
        # Cycles' lookup direction = M (our world direction): three dot products, no Euler angles.
        coord = nt.nodes.new("ShaderNodeTexCoord")
        combine = nt.nodes.new("ShaderNodeCombineXYZ")
        for i, row in enumerate(spec["rows"]):
            dot = nt.nodes.new("ShaderNodeVectorMath")
            dot.operation = "DOT_PRODUCT"
            dot.inputs[1].default_value = tuple(row)
            nt.links.new(coord.outputs["Generated"], dot.inputs[0])
            nt.links.new(dot.outputs["Value"], combine.inputs[i])
        nt.links.new(combine.outputs["Vector"], env.inputs["Vector"])
        nt.links.new(env.outputs["Color"], bg.inputs["Color"])
        # The importance map at the source map's resolution: "Auto" picks 4096 x 2048 for any map,
        # which costs 2.5 s a render here (ours builds its tables in 0.2 s).
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = env.image.size[0]
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    bpy.context.scene.world = world


def build_lights(lights):
    for i, l in enumerate(lights):
        data = bpy.data.lights.new("light%d" % i, type="SPOT" if l["type"] == "spot" else "POINT")
        data.energy = l["energy"]
        data.color = l["color"]
        data.shadow_soft_size = 0.0  # a delta light, as ours (Blender's default radius is 0.1 m)
        if l["type"] == "spot":
            data.spot_size = l["spot_size"]
            data.spot_blend = l["spot_blend"]
            data.show_cone = False
        obj = bpy.data.objects.new("light%d" % i, data)
        obj.location = Vector(l["position"])
        if l["type"] == "spot":  # a Blender light shines along its local -Z
            obj.rotation_euler = Vector(l["direction"]).to_track_quat("-Z", "Y").to_euler()
        bpy.context.scene.collection.objects.link(obj)


def build_camera(spec):
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "VERTICAL"
    data.angle_y = spec["fov_y_rad"]
    data.clip_start = 1e-4
    data.clip_end = 1e4
    cam = bpy.data.objects.new("camera", data)
    cam.matrix_world = Matrix(spec["matrix"])  # columns: right, true up, -forward; position
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam


def configure(spec):
    scene = bpy.context.scene
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    c.device = "CPU"
    r.resolution_x, r.resolution_y = spec["width"], spec["height"]
    r.resolution_percentage = 100
    r.threads_mode = "FIXED"
    r.threads = spec["threads"]
    r.film_transparent = False
    c.samples = spec["spp"]
    c.seed = spec["seed"]
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.use_preview_denoising = False
    scene.view_layers[0].cycles.use_denoising = False
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = spec["bounces"]
    c.transparent_max_bounces = spec["bounces"]
    c.volume_bounces = 0
    c.sample_clamp_direct = 0.0  # 0 = no clamping
    c.sample_clamp_indirect = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = True
    c.caustics_refractive = True
    c.light_sampling_threshold = 0.0
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0  # one pixel: uniform over the pixel, as ours
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    s = r.image_settings
    s.file_format = "OPEN_EXR"
    s.color_depth = "32"
    s.color_mode = "RGB"
    s.exr_codec = "ZIP"


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 1:
        raise SystemExit("cycles_scene.py: expected -- SPEC.json")
    with open(argv[0]) as f:
        spec = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = build_mesh(spec["mesh"])
    build_material(obj, spec["material"])
    build_world(spec["environment"])
    build_lights(spec["lights"])
    build_camera(spec["camera"])
    configure(spec)
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=False)
    seconds = time.perf_counter() - t0
    bpy.data.images["Render Result"].save_render(spec["output"])
    with open(spec["timing"], "w") as f:
        json.dump({"seconds": seconds, "blender": bpy.app.version_string}, f)


main()
