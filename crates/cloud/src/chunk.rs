/// A chunk of points in columns: world coordinates in f64 and intensity.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointChunk {
    /// x (easting), metres
    pub x: Vec<f64>,
    /// y (northing), metres
    pub y: Vec<f64>,
    /// z (up), metres
    pub z: Vec<f64>,
    /// intensity, 0-65535 (0 when the source has none)
    pub intensity: Vec<u16>,
}

impl PointChunk {
    /// An empty chunk with room for `n` points.
    pub fn with_capacity(n: usize) -> Self {
        PointChunk {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            intensity: Vec::with_capacity(n),
        }
    }
    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Remove all points, keep the allocation.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.intensity.clear();
    }
    /// Append one point.
    pub fn push(&mut self, p: [f64; 3], intensity: u16) {
        self.x.push(p[0]);
        self.y.push(p[1]);
        self.z.push(p[2]);
        self.intensity.push(intensity);
    }
    /// Point `i` as `[x, y, z]`.
    pub fn point(&self, i: usize) -> [f64; 3] {
        [self.x[i], self.y[i], self.z[i]]
    }
    /// Append all points of another chunk.
    pub fn extend_from(&mut self, other: &PointChunk) {
        self.x.extend_from_slice(&other.x);
        self.y.extend_from_slice(&other.y);
        self.z.extend_from_slice(&other.z);
        self.intensity.extend_from_slice(&other.intensity);
    }
    /// The points as `[x, y, z]` rows (for small clouds and kd-trees).
    pub fn to_rows(&self) -> Vec<[f64; 3]> {
        (0..self.len()).map(|i| self.point(i)).collect()
    }
    /// Keep the points whose flag is true.
    pub fn retain_mask(&mut self, keep: &[bool]) {
        let mut k = 0;
        for i in 0..self.len() {
            if keep[i] {
                self.x[k] = self.x[i];
                self.y[k] = self.y[i];
                self.z[k] = self.z[i];
                self.intensity[k] = self.intensity[i];
                k += 1;
            }
        }
        self.x.truncate(k);
        self.y.truncate(k);
        self.z.truncate(k);
        self.intensity.truncate(k);
    }
}
