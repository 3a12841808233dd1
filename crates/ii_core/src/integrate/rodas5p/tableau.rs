//! The coefficients of Rodas5P (Steinebach, 2023), in the form of Hairer & Wanner (*Solving
//! ODEs II*, §IV.7, (7.25)) that needs no multiplication by the Jacobian:
//!
//! ```text
//! (I/(hγ) − J)·u_i = f(t + c_i·h, y + Σ_{j<i} a_ij·u_j) + Σ_{j<i} (C_ij/h)·u_j + h·d_i·f_t
//! y1 = y + Σ_{j<8} a_8j·u_j + u_8
//! ```
//!
//! The method is stiffly accurate: the last two stages sit at `t + h`, each adding its
//! increment to the stage before, so the 4th-order embedded solution is the last stage's
//! point and the error estimate is `u_8` itself. The order conditions are checked in
//! `tests/rodas5p.rs` (the solution to order 5, the embedded one to order 4).

/// Stages.
pub const S: usize = 8;

/// The diagonal γ of the method's Γ.
pub const GAMMA: f64 = 0.211_937_563_194_290_14;

/// `a_ij`, strictly lower triangular; rows 7 and 8 are row 6 plus the previous increment.
pub const A: [[f64; S]; S] = {
    let mut a = [[0.0; S]; S];
    a[1][0] = 3.0;
    a[2] = [
        2.849394379747939,
        0.45842242204463923,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    a[3] = [
        -6.954028509809101,
        2.489845061869568,
        -10.358996098473584,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    a[4] = [
        2.8029986275628964,
        0.5072464736228206,
        -0.3988312541770524,
        -0.04721187230404641,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    a[5] = [
        -7.502846399306121,
        2.561846144803919,
        -11.627539656261098,
        -0.18268767659942256,
        0.030198172008377946,
        0.0,
        0.0,
        0.0,
    ];
    let mut j = 0;
    while j < 5 {
        a[6][j] = a[5][j];
        a[7][j] = a[5][j];
        j += 1;
    }
    a[6][5] = 1.0;
    a[7][5] = 1.0;
    a[7][6] = 1.0;
    a
};

/// `C_ij`, strictly lower triangular.
pub const C: [[f64; S]; S] = {
    let mut c = [[0.0; S]; S];
    c[1][0] = -14.155112264123755;
    c[2][0] = -17.97296035885952;
    c[2][1] = -2.859693295451294;
    c[3] = [
        147.12150275711716,
        -1.41221402718213,
        71.68940251302358,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    c[4] = [
        165.43517024871676,
        -0.4592823456491126,
        42.90938336958603,
        -5.961986721573306,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    c[5] = [
        24.854864614690072,
        -3.0009227002832186,
        47.4931110020768,
        5.5814197821558125,
        -0.6610691825249471,
        0.0,
        0.0,
        0.0,
    ];
    c[6] = [
        30.91273214028599,
        -3.1208243349937974,
        77.79954646070892,
        34.28646028294783,
        -19.097331116725623,
        -28.087943162872662,
        0.0,
        0.0,
    ];
    c[7] = [
        37.80277123390563,
        -3.2571969029072276,
        112.26918849496327,
        66.9347231244047,
        -40.06618937091002,
        -54.66780262877968,
        -9.48861652309627,
        0.0,
    ];
    c
};

/// The stages' nodes `c_i`.
pub const NODES: [f64; S] = [
    0.0,
    0.6358126895828704,
    0.4095798393397535,
    0.9769306725060716,
    0.4288403609558664,
    1.0,
    1.0,
    1.0,
];

/// `d_i`, the weights of `h·f_t` (the row sums of Γ).
pub const D: [f64; S] = [
    0.21193756319429014,
    -0.42387512638858027,
    -0.3384627126235924,
    1.8046452872882734,
    2.325825639765069,
    0.0,
    0.0,
    0.0,
];

/// The solution's weights on the increments: `y1 = y + Σ M_i·u_i` (row 8 of A, plus `u_8`).
pub const M: [f64; S] = {
    let mut m = A[S - 1];
    m[S - 1] = 1.0;
    m
};

/// The embedded solution's weights: the last stage's point, row 8 of A.
pub const M_HAT: [f64; S] = A[S - 1];

/// The continuous extension's coefficients (Steinebach 2023, the `h` rows of the published
/// tableau): with `K_j = Σ_i H[j][i]·u_i`, the solution at `t + θ·h` is
/// `(1 − θ)·y + θ·(y1 + (1 − θ)·(K_0 + θ·(K_1 + θ·K_2)))`, built from the stages alone (no
/// slope at the ends), so that directions the step damps hard are interpolated as damped.
pub const H: [[f64; S]; 3] = [
    [
        25.948786856663858,
        -2.5579724845846235,
        10.433815404888879,
        -2.3679251022685204,
        0.524948541321073,
        1.1241088310450404,
        0.4272876194431874,
        -0.17202221070155493,
    ],
    [
        -9.91568850695171,
        -0.9689944594115154,
        3.0438037242978453,
        -24.495224566215796,
        20.176138334709044,
        15.98066361424651,
        -6.789040303419874,
        -6.710236069923372,
    ],
    [
        11.419903575922262,
        2.8879645146136994,
        72.92137995996029,
        80.12511834622643,
        -52.072871366152654,
        -59.78993625266729,
        -0.15582684282751913,
        4.883087185713722,
    ],
];
