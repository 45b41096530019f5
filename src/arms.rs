//! Named arm points: which arm ([`Side`]), and the shoulder, elbow and wrist of each
//! ([`ArmPoints`]), so that stages hand each other `paths.left.elbow` rather than `paths[1]`.
//!
//! ```
//! use bimanual::arms::{ArmPoints, PerArm, Side};
//!
//! let lengths = PerArm::new(0.22, 0.24);
//! assert_eq!(lengths[Side::Right], 0.24);
//! let arm = ArmPoints { shoulder: 0.0, elbow: 0.22, wrist: 0.5 };
//! assert_eq!(arm.map(|x| 2.0 * x).wrist, 1.0);
//! ```

use std::ops::{Index, IndexMut};

use serde::{Deserialize, Serialize};

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left arm.
    Left,
    /// The right arm.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// "left" or "right".
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The other arm.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// One value per arm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PerArm<T> {
    /// The left arm's.
    pub left: T,
    /// The right arm's.
    pub right: T,
}

impl<T> PerArm<T> {
    /// From the left and the right value.
    pub const fn new(left: T, right: T) -> Self {
        Self { left, right }
    }

    /// The same value for both arms.
    pub fn both(value: T) -> Self
    where
        T: Clone,
    {
        Self {
            left: value.clone(),
            right: value,
        }
    }

    /// One value per side from a function of the side.
    pub fn from_fn(mut f: impl FnMut(Side) -> T) -> Self {
        let left = f(Side::Left);
        Self {
            left,
            right: f(Side::Right),
        }
    }

    /// Applies `f` to both values (left first).
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerArm<U> {
        let left = f(self.left);
        PerArm {
            left,
            right: f(self.right),
        }
    }

    /// References to both values.
    pub fn as_ref(&self) -> PerArm<&T> {
        PerArm {
            left: &self.left,
            right: &self.right,
        }
    }

    /// `(side, value)` pairs, left first.
    pub fn iter(&self) -> impl Iterator<Item = (Side, &T)> {
        [(Side::Left, &self.left), (Side::Right, &self.right)].into_iter()
    }

    /// Fallible [`Self::from_fn`]: the first error wins (left first).
    ///
    /// # Errors
    /// Whatever `f` returns.
    pub fn try_from_fn<E>(mut f: impl FnMut(Side) -> Result<T, E>) -> Result<Self, E> {
        let left = f(Side::Left)?;
        Ok(Self {
            left,
            right: f(Side::Right)?,
        })
    }
}

impl<T> Index<Side> for PerArm<T> {
    type Output = T;
    fn index(&self, side: Side) -> &T {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

impl<T> IndexMut<Side> for PerArm<T> {
    fn index_mut(&mut self, side: Side) -> &mut T {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }
}

/// A point of a human arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArmPoint {
    /// The shoulder.
    Shoulder,
    /// The elbow.
    Elbow,
    /// The wrist.
    Wrist,
}

impl ArmPoint {
    /// Proximal to distal.
    pub const ALL: [ArmPoint; 3] = [ArmPoint::Shoulder, ArmPoint::Elbow, ArmPoint::Wrist];

    /// "shoulder", "elbow" or "wrist".
    pub fn name(self) -> &'static str {
        match self {
            ArmPoint::Shoulder => "shoulder",
            ArmPoint::Elbow => "elbow",
            ArmPoint::Wrist => "wrist",
        }
    }
}

/// One value per point of an arm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArmPoints<T> {
    /// The shoulder's.
    pub shoulder: T,
    /// The elbow's.
    pub elbow: T,
    /// The wrist's.
    pub wrist: T,
}

impl<T> ArmPoints<T> {
    /// One value per point from a function of the point.
    pub fn from_fn(mut f: impl FnMut(ArmPoint) -> T) -> Self {
        let shoulder = f(ArmPoint::Shoulder);
        let elbow = f(ArmPoint::Elbow);
        Self {
            shoulder,
            elbow,
            wrist: f(ArmPoint::Wrist),
        }
    }

    /// Applies `f` to the three values (proximal first).
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> ArmPoints<U> {
        let shoulder = f(self.shoulder);
        let elbow = f(self.elbow);
        ArmPoints {
            shoulder,
            elbow,
            wrist: f(self.wrist),
        }
    }

    /// `(point, value)` pairs, proximal first.
    pub fn iter(&self) -> impl Iterator<Item = (ArmPoint, &T)> {
        [
            (ArmPoint::Shoulder, &self.shoulder),
            (ArmPoint::Elbow, &self.elbow),
            (ArmPoint::Wrist, &self.wrist),
        ]
        .into_iter()
    }
}

impl<T> Index<ArmPoint> for ArmPoints<T> {
    type Output = T;
    fn index(&self, p: ArmPoint) -> &T {
        match p {
            ArmPoint::Shoulder => &self.shoulder,
            ArmPoint::Elbow => &self.elbow,
            ArmPoint::Wrist => &self.wrist,
        }
    }
}

impl<T> IndexMut<ArmPoint> for ArmPoints<T> {
    fn index_mut(&mut self, p: ArmPoint) -> &mut T {
        match p {
            ArmPoint::Shoulder => &mut self.shoulder,
            ArmPoint::Elbow => &mut self.elbow,
            ArmPoint::Wrist => &mut self.wrist,
        }
    }
}

/// The six points of both arms.
pub type Skeleton<T> = PerArm<ArmPoints<T>>;

impl<T> Skeleton<T> {
    /// `(side, point, value)` for all six, left arm first, proximal to distal.
    pub fn points(&self) -> impl Iterator<Item = (Side, ArmPoint, &T)> {
        self.iter()
            .flat_map(|(side, arm)| arm.iter().map(move |(p, v)| (side, p, v)))
    }

    /// One value per point of both arms from a function of the side and the point.
    pub fn from_points(mut f: impl FnMut(Side, ArmPoint) -> T) -> Self {
        PerArm::from_fn(|side| ArmPoints::from_fn(|p| f(side, p)))
    }

    /// Fallible [`Self::from_points`]: the first error wins (left arm first, proximal first).
    ///
    /// # Errors
    /// Whatever `f` returns.
    pub fn try_from_points<E>(mut f: impl FnMut(Side, ArmPoint) -> Result<T, E>) -> Result<Self, E> {
        PerArm::try_from_fn(|side| {
            Ok(ArmPoints {
                shoulder: f(side, ArmPoint::Shoulder)?,
                elbow: f(side, ArmPoint::Elbow)?,
                wrist: f(side, ArmPoint::Wrist)?,
            })
        })
    }
}

/// The four links of the two arms and the distance between the wrists.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Links<T> {
    /// Shoulder to elbow, per arm.
    pub upper_arm: PerArm<T>,
    /// Elbow to wrist, per arm.
    pub forearm: PerArm<T>,
    /// Left wrist to right wrist.
    pub wrists: T,
}

/// One of the five distances of [`Links`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Link {
    /// Shoulder to elbow of one arm.
    UpperArm(Side),
    /// Elbow to wrist of one arm.
    Forearm(Side),
    /// Between the wrists.
    Wrists,
}

impl Link {
    /// The five, in report order: left upper arm, left forearm, right upper arm, right
    /// forearm, wrists.
    pub const ALL: [Link; 5] = [
        Link::UpperArm(Side::Left),
        Link::Forearm(Side::Left),
        Link::UpperArm(Side::Right),
        Link::Forearm(Side::Right),
        Link::Wrists,
    ];

    /// The report's name: `left_upper_arm`, ..., `wrist_distance`.
    pub fn name(self) -> &'static str {
        match self {
            Link::UpperArm(Side::Left) => "left_upper_arm",
            Link::Forearm(Side::Left) => "left_forearm",
            Link::UpperArm(Side::Right) => "right_upper_arm",
            Link::Forearm(Side::Right) => "right_forearm",
            Link::Wrists => "wrist_distance",
        }
    }

    /// The two points the link joins.
    pub fn ends(self) -> [(Side, ArmPoint); 2] {
        match self {
            Link::UpperArm(s) => [(s, ArmPoint::Shoulder), (s, ArmPoint::Elbow)],
            Link::Forearm(s) => [(s, ArmPoint::Elbow), (s, ArmPoint::Wrist)],
            Link::Wrists => [(Side::Left, ArmPoint::Wrist), (Side::Right, ArmPoint::Wrist)],
        }
    }
}

impl<T> Links<T> {
    /// One value per link from a function of the link.
    pub fn from_fn(mut f: impl FnMut(Link) -> T) -> Self {
        let ul = f(Link::UpperArm(Side::Left));
        let fl = f(Link::Forearm(Side::Left));
        let ur = f(Link::UpperArm(Side::Right));
        let fr = f(Link::Forearm(Side::Right));
        Self {
            upper_arm: PerArm::new(ul, ur),
            forearm: PerArm::new(fl, fr),
            wrists: f(Link::Wrists),
        }
    }

    /// The value of one link.
    pub fn get(&self, link: Link) -> &T {
        match link {
            Link::UpperArm(s) => &self.upper_arm[s],
            Link::Forearm(s) => &self.forearm[s],
            Link::Wrists => &self.wrists,
        }
    }

    /// `(link, value)` in report order.
    pub fn iter(&self) -> impl Iterator<Item = (Link, &T)> {
        Link::ALL.into_iter().map(move |l| (l, self.get(l)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_name_their_ends_in_report_order() {
        let names: Vec<_> = Link::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(
            names,
            [
                "left_upper_arm",
                "left_forearm",
                "right_upper_arm",
                "right_forearm",
                "wrist_distance"
            ]
        );
        assert_eq!(
            Link::Forearm(Side::Right).ends(),
            [(Side::Right, ArmPoint::Elbow), (Side::Right, ArmPoint::Wrist)]
        );
        let l = Links::from_fn(|l| l.name().len());
        assert_eq!(*l.get(Link::Wrists), "wrist_distance".len());
        assert_eq!(l.upper_arm.right, "right_upper_arm".len());
    }

    #[test]
    fn skeleton_points_go_left_first_proximal_to_distal() {
        let s = Skeleton::from_points(|side, p| format!("{}_{}", p.name(), side.name()));
        let order: Vec<_> = s.points().map(|(_, _, v)| v.clone()).collect();
        assert_eq!(
            order,
            [
                "shoulder_left",
                "elbow_left",
                "wrist_left",
                "shoulder_right",
                "elbow_right",
                "wrist_right"
            ]
        );
    }
}
