//! A pre-pass over URDF text with a real XML parser (roxmltree), so that what urdfdom loads we
//! load too: urdf-rs's serde reader is stricter than urdfdom about things that do not touch
//! the kinematic tree. The pass keeps `<link>`, `<joint>` and top-level `<material>` elements
//! and writes them back out; on the way it
//! - ignores comments (xacro text inside `<!-- -->` is not xacro),
//! - drops leftover `<xacro:…>` elements outside links and joints, with a warning naming their
//!   lines, but refuses a file whose links or joints hold xacro elements or `${…}` values (it
//!   really needs expanding),
//! - drops `<gazebo>`, `<transmission>` and every other element outside the tree,
//! - gives a `<material>` without a `name` one, keeps the first of several materials in a
//!   `<visual>` (warning), and drops empty `<texture>`s,
//! - drops a `<visual>` or `<collision>` whose geometry is unknown or lacks the attributes its
//!   kind needs (a cylinder's `radius` and `length`, ...; warning: that link gets no shape from
//!   it),
//! - turns a capsule given by its end points (`<capsule sp="…" ep="…" radius="…"/>`, as
//!   Rainbow Robotics' RB-Y1 model writes it, which urdfdom reads) into urdf-rs's `radius` +
//!   `length` along z, the origin moved to the points' midpoint and turned onto their line,
//! - says so when the robot has no link.
//!
//! urdf-rs then parses the cleaned text. roxmltree parses without recursion and refuses
//! nesting deeper than its limit, which bounds what reaches urdf-rs.

use std::fmt::Write as _;
use std::path::Path;

use roxmltree::{Document, Node, ParsingOptions};

use crate::robot::error::RobotError;

/// The namespace xacro's elements live in (declared with and without `www.`).
const XACRO_NS: &str = "http://ros.org/wiki/xacro";

fn is_xacro(n: Node<'_, '_>) -> bool {
    n.tag_name()
        .namespace()
        .is_some_and(|ns| ns.ends_with("ros.org/wiki/xacro"))
}
/// Deepest element nesting accepted (a URDF needs about 5).
const MAX_DEPTH: usize = 64;
/// Geometry elements urdf-rs knows.
const GEOMETRIES: [&str; 5] = ["box", "cylinder", "sphere", "mesh", "capsule"];

/// The cleaned URDF text and the warnings of the pass.
pub(crate) fn clean(text: &str, path: &Path) -> Result<(String, Vec<String>), RobotError> {
    let parse_error = |message: String| RobotError::UrdfParse {
        path: path.to_path_buf(),
        message,
    };
    let options = || ParsingOptions {
        allow_dtd: true,
        ..ParsingOptions::default()
    };
    // A leftover `<xacro:…>` in a file that does not declare the prefix is not well-formed
    // XML; urdfdom reads it anyway, so declare it and parse again.
    let declared;
    let doc = match Document::parse_with_options(text, options()) {
        Ok(d) => d,
        Err(roxmltree::Error::UnknownNamespace(prefix, _)) if prefix == "xacro" => {
            declared = text.replacen("<robot", &format!("<robot xmlns:xacro=\"{XACRO_NS}\""), 1);
            Document::parse_with_options(&declared, options()).map_err(|e| parse_error(e.to_string()))?
        }
        Err(e) => return Err(parse_error(e.to_string())),
    };
    // The writer below recurses into links and joints: bound the nesting first, in one pass in
    // document order (a parent comes before its children), without recursion.
    let mut depth: Vec<u32> = Vec::new();
    for n in doc.descendants() {
        let id = n.id().get() as usize;
        if depth.len() <= id {
            depth.resize(id + 1, 0);
        }
        let d = n
            .parent()
            .map_or(0, |p| depth.get(p.id().get() as usize).copied().unwrap_or(0) + 1);
        depth[id] = d;
        if d as usize > MAX_DEPTH {
            return Err(parse_error(format!(
                "line {}: elements nested deeper than {MAX_DEPTH} levels (a URDF needs about 5)",
                doc.text_pos_at(n.range().start).row
            )));
        }
    }
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(parse_error(format!(
            "the root element is <{}>, not <robot>",
            root.tag_name().name()
        )));
    }
    let mut w = Writer {
        doc: &doc,
        out: String::with_capacity(text.len()),
        warnings: Vec::new(),
        path,
    };
    w.out.push_str("<robot");
    if let Some(name) = root.attribute("name") {
        let _ = write!(w.out, " name=\"{}\"", escape(name));
    }
    w.out.push('>');
    let mut links = 0;
    let mut leftover = Vec::new();
    for child in root.children().filter(Node::is_element) {
        let tag = child.tag_name();
        if is_xacro(child) {
            // An include brings in more of the model: the file is not expanded.
            if tag.name() == "include" {
                return Err(RobotError::xacro(path));
            }
            leftover.push(format!("<xacro:{}> at line {}", tag.name(), w.line(child)));
            continue;
        }
        match tag.name() {
            "link" => {
                links += 1;
                w.check_no_xacro(child)?;
                w.link(child);
            }
            "joint" => {
                w.check_no_xacro(child)?;
                w.element(child);
            }
            "material" => w.material(child),
            _ => {}
        }
    }
    w.out.push_str("</robot>");
    if links == 0 {
        return Err(RobotError::InvalidTree {
            path: path.to_path_buf(),
            message: "the robot has no <link>".into(),
        });
    }
    if !leftover.is_empty() {
        w.warnings.push(format!(
            "{}: ignored {} leftover xacro element(s) outside the kinematic tree: {}",
            path.display(),
            leftover.len(),
            leftover.join(", ")
        ));
    }
    Ok((w.out, w.warnings))
}

struct Writer<'a, 'input> {
    doc: &'a Document<'input>,
    out: String,
    warnings: Vec<String>,
    path: &'a Path,
}

impl Writer<'_, '_> {
    fn line(&self, n: Node<'_, '_>) -> u32 {
        self.doc.text_pos_at(n.range().start).row
    }

    /// A link's or joint's subtree must not hold xacro elements or `${…}` values.
    fn check_no_xacro(&self, n: Node<'_, '_>) -> Result<(), RobotError> {
        let bad = n
            .descendants()
            .filter(Node::is_element)
            .find(|d| is_xacro(*d) || d.attributes().any(|a| a.value().contains("${")));
        match bad {
            None => Ok(()),
            Some(d) => Err(RobotError::UrdfParse {
                path: self.path.to_path_buf(),
                message: format!(
                    "line {}: <{}> of {} `{}` holds unexpanded xacro; expand the file first (`xacro {} > model.urdf`)",
                    self.line(d),
                    d.tag_name().name(),
                    n.tag_name().name(),
                    n.attribute("name").unwrap_or("?"),
                    self.path.file_name().map(|f| f.to_string_lossy()).unwrap_or_default()
                ),
            }),
        }
    }

    fn open(&mut self, n: Node<'_, '_>) {
        let _ = write!(self.out, "<{}", n.tag_name().name());
        for a in n.attributes().filter(|a| a.namespace().is_none()) {
            let _ = write!(self.out, " {}=\"{}\"", a.name(), escape(a.value()));
        }
    }

    /// The element and its (non-namespaced) element children, as they are.
    fn element(&mut self, n: Node<'_, '_>) {
        self.open(n);
        let children: Vec<_> = n
            .children()
            .filter(|c| c.is_element() && c.tag_name().namespace().is_none())
            .collect();
        if children.is_empty() {
            self.out.push_str("/>");
            return;
        }
        self.out.push('>');
        for c in children {
            self.element(c);
        }
        let _ = write!(self.out, "</{}>", n.tag_name().name());
    }

    fn link(&mut self, n: Node<'_, '_>) {
        self.open(n);
        self.out.push('>');
        let name = n.attribute("name").unwrap_or("?");
        for c in n.children().filter(Node::is_element) {
            match c.tag_name().name() {
                "inertial" => self.element(c),
                kind @ ("visual" | "collision") => {
                    let geometry = c
                        .children()
                        .find(|g| g.has_tag_name("geometry"))
                        .and_then(|g| g.children().find(Node::is_element));
                    let known = geometry.is_some_and(|g| GEOMETRIES.contains(&g.tag_name().name()));
                    let missing = geometry.and_then(missing_attribute);
                    if !known || missing.is_some() {
                        self.warnings.push(format!(
                            "{}: line {}: link `{name}` has a <{kind}> with {}; it is ignored",
                            self.path.display(),
                            self.line(c),
                            match (geometry, missing) {
                                (None, _) => "no geometry".to_string(),
                                (Some(g), Some(m)) if known =>
                                    format!("a <{}> without `{m}`", g.tag_name().name()),
                                (Some(g), _) => format!("an unknown geometry <{}>", g.tag_name().name()),
                            }
                        ));
                        continue;
                    }
                    self.shape(c, name);
                }
                _ => {}
            }
        }
        self.out.push_str("</link>");
    }

    /// A `<visual>` or `<collision>`: origin, geometry, and (visual) the first material.
    fn shape(&mut self, n: Node<'_, '_>, link: &str) {
        self.open(n);
        self.out.push('>');
        let mut materials = 0;
        let capsule = n
            .children()
            .find(|g| g.has_tag_name("geometry"))
            .and_then(|g| g.children().find(|c| c.has_tag_name("capsule")))
            .and_then(end_point_capsule);
        if let Some(c) = &capsule {
            let origin = n.children().find(|o| o.has_tag_name("origin"));
            let attr = |name: &str| origin.and_then(|o| o.attribute(name)).and_then(triple);
            let (xyz, rpy) = c.origin(attr("xyz").unwrap_or([0.0; 3]), attr("rpy").unwrap_or([0.0; 3]));
            let _ = write!(
                self.out,
                "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><geometry><capsule radius=\"{}\" length=\"{}\"/></geometry>",
                xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2], c.radius, c.length
            );
        }
        for c in n.children().filter(Node::is_element) {
            match c.tag_name().name() {
                "origin" | "geometry" if capsule.is_some() => {}
                "origin" | "geometry" => self.element(c),
                "material" => {
                    materials += 1;
                    if materials == 1 {
                        self.material(c);
                    }
                }
                _ => {}
            }
        }
        if materials > 1 {
            self.warnings.push(format!(
                "{}: line {}: link `{link}` has {materials} materials in one <visual>; the first is used",
                self.path.display(),
                self.line(n)
            ));
        }
        let _ = write!(self.out, "</{}>", n.tag_name().name());
    }

    /// A material, named (urdf-rs needs a name; urdfdom does not), without empty textures.
    fn material(&mut self, n: Node<'_, '_>) {
        let _ = write!(
            self.out,
            "<material name=\"{}\">",
            escape(n.attribute("name").unwrap_or(""))
        );
        for c in n.children().filter(Node::is_element) {
            match c.tag_name().name() {
                "color" => self.element(c),
                "texture" if c.attribute("filename").is_some_and(|f| !f.is_empty()) => self.element(c),
                _ => {}
            }
        }
        self.out.push_str("</material>");
    }
}

/// The attribute a known geometry element lacks (`None`: it has what its kind needs, or the
/// kind is not known here). A capsule needs `radius` and either `length` or `sp` and `ep`.
fn missing_attribute(g: Node<'_, '_>) -> Option<&'static str> {
    let needs: &[&'static str] = match g.tag_name().name() {
        "box" => &["size"],
        "cylinder" => &["radius", "length"],
        "sphere" => &["radius"],
        "mesh" => &["filename"],
        "capsule" if g.attribute("length").is_none() && g.attribute("sp").is_some() => &["radius", "ep"],
        "capsule" if g.attribute("length").is_none() && g.attribute("ep").is_some() => &["radius", "sp"],
        "capsule" => &["radius", "length"],
        _ => &[],
    };
    needs.iter().copied().find(|a| g.attribute(*a).is_none())
}

/// Three numbers separated by whitespace.
fn triple(v: &str) -> Option<[f64; 3]> {
    let mut it = v.split_whitespace().map(str::parse::<f64>);
    let out = [it.next()?.ok()?, it.next()?.ok()?, it.next()?.ok()?];
    (it.next().is_none() && out.iter().all(|x| x.is_finite())).then_some(out)
}

/// A capsule given by its end points `sp`, `ep` (in the shape's origin frame) and radius.
struct EndPointCapsule {
    sp: crate::Vector3,
    ep: crate::Vector3,
    radius: f64,
    length: f64,
}

/// The end-point form of a `<capsule>` (without `length`), when its three attributes parse.
fn end_point_capsule(c: Node<'_, '_>) -> Option<EndPointCapsule> {
    if c.attribute("length").is_some() {
        return None;
    }
    let (sp, ep) = (triple(c.attribute("sp")?)?, triple(c.attribute("ep")?)?);
    let radius: f64 = c.attribute("radius")?.parse().ok()?;
    let (sp, ep) = (crate::Vector3::from(sp), crate::Vector3::from(ep));
    Some(EndPointCapsule {
        sp,
        ep,
        radius,
        length: (ep - sp).norm(),
    })
}

impl EndPointCapsule {
    /// The origin (`xyz`, `rpy`) of the same capsule along z: the shape's origin (`xyz`,
    /// `rpy`, URDF's fixed-axis roll-pitch-yaw) then the end points' midpoint, turned so that
    /// z runs from `sp` to `ep` (any turn about that line: the capsule is round).
    fn origin(&self, xyz: [f64; 3], rpy: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        use crate::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
        let outer = Isometry3::from_parts(
            Translation3::from(Vector3::from(xyz)),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        );
        let axis = self.ep - self.sp;
        let turn = if self.length > 0.0 {
            UnitQuaternion::rotation_between(&Vector3::z(), &axis)
                .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
        } else {
            UnitQuaternion::identity()
        };
        let inner = Isometry3::from_parts(Translation3::from((self.sp + self.ep) * 0.5), turn);
        let whole = outer * inner;
        let (r, p, y) = whole.rotation.euler_angles();
        let t = whole.translation.vector;
        ([t.x, t.y, t.z], [r, p, y])
    }
}

fn escape(v: &str) -> String {
    v.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cleaned(xml: &str) -> Result<(String, Vec<String>), RobotError> {
        clean(xml, Path::new("t.urdf"))
    }

    #[test]
    fn comments_gazebo_and_leftover_xacro_outside_the_tree_are_dropped() {
        let (out, warnings) = cleaned(
            "<robot name=\"r\"><!-- <xacro:macro name=\"m\"/> --><link name=\"a\"/>\
             <xacro:gazebo_plugin name=\"p\"/><gazebo><plugin/></gazebo></robot>",
        )
        .unwrap();
        assert_eq!(out, "<robot name=\"r\"><link name=\"a\"></link></robot>");
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("<xacro:gazebo_plugin> at line 1"),
            "{warnings:?}"
        );
    }

    #[test]
    fn xacro_inside_the_tree_is_an_error() {
        let e = cleaned(
            "<robot name=\"r\"><link name=\"a\"><visual><origin xyz=\"${x} 0 0\"/></visual></link></robot>",
        )
        .unwrap_err();
        assert!(e.to_string().contains("unexpanded xacro"), "{e}");
        let e = cleaned("<robot name=\"r\" xmlns:xacro=\"http://ros.org/wiki/xacro\"><joint name=\"j\"><xacro:insert_block name=\"b\"/></joint></robot>")
            .unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
    }

    #[test]
    fn materials_and_unknown_geometry_are_tolerated_with_warnings() {
        let (out, warnings) = cleaned(
            "<robot name=\"r\"><link name=\"a\"><visual><geometry><box size=\"1 1 1\"/></geometry>\
             <material><color rgba=\"1 0 0 1\"/></material><material name=\"m2\"/></visual>\
             <collision><geometry><superquadric/></geometry></collision></link></robot>",
        )
        .unwrap();
        assert!(
            out.contains("<material name=\"\"><color rgba=\"1 0 0 1\"/></material></visual>"),
            "{out}"
        );
        assert!(!out.contains("m2") && !out.contains("collision"), "{out}");
        assert_eq!(warnings.len(), 2, "{warnings:?}");
    }

    /// The end points (link frame) of the capsule the cleaned text of one `<collision>` gives:
    /// its origin (URDF rpy: fixed-axis roll, pitch, yaw, as nalgebra's `from_euler_angles`)
    /// applied to (0, 0, ∓length/2).
    fn capsule_ends(out: &str) -> (crate::Vector3, crate::Vector3, f64) {
        use crate::nalgebra::{Isometry3, Translation3, UnitQuaternion};
        let attr = |name: &str| -> String {
            let at = out.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
            out[at..at + out[at..].find('"').unwrap()].to_string()
        };
        let xyz = triple(&attr("xyz")).unwrap();
        let rpy = triple(&attr("rpy")).unwrap();
        let length: f64 = attr("length").parse().unwrap();
        let radius: f64 = attr("radius").parse().unwrap();
        let pose = Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        );
        let end = |z: f64| (pose * crate::Point3::new(0.0, 0.0, z)).coords;
        (end(-0.5 * length), end(0.5 * length), radius)
    }

    #[test]
    fn a_capsule_given_by_its_end_points_becomes_radius_and_length() {
        // RB-Y1's form: from (0, 0, 0) to (−0.23, 0, 0), radius 0.105, no origin.
        let (out, warnings) = cleaned(
            "<robot name=\"r\"><link name=\"a\"><collision><geometry>\
             <capsule sp=\"0 0 0\" ep=\"-0.23 0 0\" radius=\"0.105\"/></geometry></collision></link></robot>",
        )
        .unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        let (a, b, r) = capsule_ends(&out);
        assert_eq!(r, 0.105);
        // The two ends at sp and ep (1e-12: rounding of the printed numbers and the turn).
        assert!((a - crate::Vector3::zeros()).norm() < 1e-12, "{out}: {a}");
        assert!(
            (b - crate::Vector3::new(-0.23, 0.0, 0.0)).norm() < 1e-12,
            "{out}: {b}"
        );
        // With an origin: yawed a quarter turn and moved; the ends where that origin puts sp
        // and ep, worked out by hand: (0.1, 0.2, 0.3) and (0.1, 0.2, 0.3) + Rz(90°)(0.2, 0, 0).
        let (out, _) = cleaned(
            "<robot name=\"r\"><link name=\"a\"><collision><origin xyz=\"0.1 0.2 0.3\" rpy=\"0 0 1.5707963267948966\"/>\
             <geometry><capsule sp=\"0 0 0\" ep=\"0.2 0 0\" radius=\"0.05\"/></geometry></collision></link></robot>",
        )
        .unwrap();
        let (a, b, _) = capsule_ends(&out);
        assert!(
            (a - crate::Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-12,
            "{out}: {a}"
        );
        assert!(
            (b - crate::Vector3::new(0.1, 0.4, 0.3)).norm() < 1e-12,
            "{out}: {b}"
        );
    }

    #[test]
    fn a_geometry_without_the_fields_its_kind_needs_is_dropped_with_a_warning() {
        let (out, warnings) = cleaned(
            "<robot name=\"r\"><link name=\"a\"><collision><geometry><cylinder radius=\"0.1\"/></geometry></collision>\
             <visual><geometry><capsule sp=\"0 0 0\" radius=\"0.1\"/></geometry></visual></link></robot>",
        )
        .unwrap();
        assert!(!out.contains("cylinder") && !out.contains("capsule"), "{out}");
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(
            warnings[0].contains("<cylinder> without `length`"),
            "{warnings:?}"
        );
        assert!(warnings[1].contains("<capsule> without `ep`"), "{warnings:?}");
    }

    #[test]
    fn deep_nesting_is_refused_not_a_stack_overflow() {
        let n = 30_000;
        let xml = format!(
            "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" type=\"fixed\">{}{}</joint></robot>",
            "<x>".repeat(n),
            "</x>".repeat(n)
        );
        let e = cleaned(&xml).unwrap_err();
        assert!(e.to_string().contains("nested deeper than 64"), "{e}");
    }

    #[test]
    fn an_empty_robot_says_so() {
        let e = cleaned("<robot name=\"empty\"/>").unwrap_err();
        assert!(e.to_string().contains("has no <link>"), "{e}");
    }
}
