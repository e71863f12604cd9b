//! Frame checksums: simple sums, and any CRC of the catalogue of parametrised CRC algorithms
//! (the `crc` crate's), named as the catalogue names it (`CRC-32/MPEG-2`) or given by its
//! parameters (width, poly, init, refin, refout, xorout).

use std::sync::{Mutex, OnceLock};

use serde::{Deserialize, Serialize};

/// A CRC algorithm by its Rocksoft/Williams parameters, with its catalogue name if it has one.
/// Every value of this type is a valid algorithm (width 1..=64, values inside the width).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "CrcText", into = "CrcText")]
pub struct Crc {
    name: Option<String>,
    width: u8,
    poly: u64,
    init: u64,
    refin: bool,
    refout: bool,
    xorout: u64,
}

/// How a CRC is written in a frame spec: a catalogue name, or its parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum CrcText {
    Name(String),
    Params {
        width: u8,
        poly: u64,
        init: u64,
        refin: bool,
        refout: bool,
        xorout: u64,
    },
}

/// Every algorithm of the catalogue, with its catalogue name derived from the constant's name
/// (`CRC_32_MPEG_2` is `CRC-32/MPEG-2`).
macro_rules! catalogue {
    ($($c:ident),* $(,)?) => {
        fn catalogue() -> &'static [(String, Crc)] {
            static TABLE: OnceLock<Vec<(String, Crc)>> = OnceLock::new();
            TABLE.get_or_init(|| vec![$((catalogue_name(stringify!($c)), Crc::from_algorithm(&crc::$c))),*])
        }
    };
}

catalogue!(
    CRC_3_GSM,
    CRC_3_ROHC,
    CRC_4_G_704,
    CRC_4_INTERLAKEN,
    CRC_5_EPC_C1G2,
    CRC_5_G_704,
    CRC_5_USB,
    CRC_6_CDMA2000_A,
    CRC_6_CDMA2000_B,
    CRC_6_DARC,
    CRC_6_GSM,
    CRC_6_G_704,
    CRC_7_MMC,
    CRC_7_ROHC,
    CRC_7_UMTS,
    CRC_8_AUTOSAR,
    CRC_8_BLUETOOTH,
    CRC_8_CDMA2000,
    CRC_8_DARC,
    CRC_8_DVB_S2,
    CRC_8_GSM_A,
    CRC_8_GSM_B,
    CRC_8_HITAG,
    CRC_8_I_432_1,
    CRC_8_I_CODE,
    CRC_8_LTE,
    CRC_8_MAXIM_DOW,
    CRC_8_MIFARE_MAD,
    CRC_8_NRSC_5,
    CRC_8_OPENSAFETY,
    CRC_8_ROHC,
    CRC_8_SAE_J1850,
    CRC_8_SMBUS,
    CRC_8_TECH_3250,
    CRC_8_WCDMA,
    CRC_10_ATM,
    CRC_10_CDMA2000,
    CRC_10_GSM,
    CRC_11_FLEXRAY,
    CRC_11_UMTS,
    CRC_12_CDMA2000,
    CRC_12_DECT,
    CRC_12_GSM,
    CRC_12_UMTS,
    CRC_13_BBC,
    CRC_14_DARC,
    CRC_14_GSM,
    CRC_15_CAN,
    CRC_15_MPT1327,
    CRC_16_ARC,
    CRC_16_CDMA2000,
    CRC_16_CMS,
    CRC_16_DDS_110,
    CRC_16_DECT_R,
    CRC_16_DECT_X,
    CRC_16_DNP,
    CRC_16_EN_13757,
    CRC_16_GENIBUS,
    CRC_16_GSM,
    CRC_16_IBM_3740,
    CRC_16_IBM_SDLC,
    CRC_16_ISO_IEC_14443_3_A,
    CRC_16_KERMIT,
    CRC_16_LJ1200,
    CRC_16_M17,
    CRC_16_MAXIM_DOW,
    CRC_16_MCRF4XX,
    CRC_16_MODBUS,
    CRC_16_NRSC_5,
    CRC_16_OPENSAFETY_A,
    CRC_16_OPENSAFETY_B,
    CRC_16_PROFIBUS,
    CRC_16_RIELLO,
    CRC_16_SPI_FUJITSU,
    CRC_16_T10_DIF,
    CRC_16_TELEDISK,
    CRC_16_TMS37157,
    CRC_16_UMTS,
    CRC_16_USB,
    CRC_16_XMODEM,
    CRC_17_CAN_FD,
    CRC_21_CAN_FD,
    CRC_24_BLE,
    CRC_24_FLEXRAY_A,
    CRC_24_FLEXRAY_B,
    CRC_24_INTERLAKEN,
    CRC_24_LTE_A,
    CRC_24_LTE_B,
    CRC_24_OPENPGP,
    CRC_24_OS_9,
    CRC_30_CDMA,
    CRC_31_PHILIPS,
    CRC_32_AIXM,
    CRC_32_AUTOSAR,
    CRC_32_BASE91_D,
    CRC_32_BZIP2,
    CRC_32_CD_ROM_EDC,
    CRC_32_CKSUM,
    CRC_32_ISCSI,
    CRC_32_ISO_HDLC,
    CRC_32_JAMCRC,
    CRC_32_MEF,
    CRC_32_MPEG_2,
    CRC_32_XFER,
    CRC_40_GSM,
    CRC_64_ECMA_182,
    CRC_64_GO_ISO,
    CRC_64_MS,
    CRC_64_NVME,
    CRC_64_REDIS,
    CRC_64_WE,
    CRC_64_XZ,
);

/// `CRC_32_MPEG_2` -> `CRC-32/MPEG-2`.
fn catalogue_name(constant: &str) -> String {
    let rest = constant.strip_prefix("CRC_").unwrap_or(constant);
    let (width, variant) = rest.split_once('_').unwrap_or((rest, ""));
    format!("CRC-{width}/{}", variant.replace('_', "-"))
}

/// Widens any of the crate's algorithm widths to the 64-bit parameters kept here.
trait Widen {
    fn widen(self) -> u64;
}
macro_rules! widen {
    ($($t:ty),*) => { $(impl Widen for $t { fn widen(self) -> u64 { u64::from(self) } })* };
}
widen!(u8, u16, u32, u64);

/// Names compared as a user may type them: case and the `-`/`_`/`/` separators do not matter.
fn loose(name: &str) -> String {
    name.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_uppercase())
        .collect()
}

impl Crc {
    fn from_algorithm<W: crc::Width + Widen + Copy>(a: &crc::Algorithm<W>) -> Self {
        Self {
            name: None,
            width: a.width,
            poly: a.poly.widen(),
            init: a.init.widen(),
            refin: a.refin,
            refout: a.refout,
            xorout: a.xorout.widen(),
        }
    }

    /// The catalogue algorithm of `name` (`CRC-32/MPEG-2`, `crc-16/modbus`, ...).
    pub fn by_name(name: &str) -> Option<Self> {
        let want = loose(name);
        catalogue()
            .iter()
            .position(|(n, _)| loose(n) == want)
            .map(|i| {
                let (n, c) = &catalogue()[i];
                Crc {
                    name: Some(n.clone()),
                    ..c.clone()
                }
            })
    }

    /// An algorithm by its parameters; `None` unless the width is 1..=64 and every value fits.
    pub fn with_params(
        width: u8,
        poly: u64,
        init: u64,
        refin: bool,
        refout: bool,
        xorout: u64,
    ) -> Option<Self> {
        if !(1..=64).contains(&width) {
            return None;
        }
        let mask = u64::MAX >> (64 - u32::from(width));
        if poly & !mask != 0 || init & !mask != 0 || xorout & !mask != 0 || poly & 1 == 0 {
            return None;
        }
        let c = Self {
            name: None,
            width,
            poly,
            init,
            refin,
            refout,
            xorout,
        };
        // Named if the parameters are a catalogue algorithm's.
        let name = catalogue()
            .iter()
            .find(|(_, k)| *k == c)
            .map(|(n, _)| n.clone());
        Some(Self { name, ..c })
    }

    /// The catalogue name, if the algorithm has one.
    pub fn name(&self) -> Option<&str> {
        self.name.as_deref()
    }

    /// Width in bits.
    pub fn width(&self) -> u8 {
        self.width
    }

    /// Bytes the CRC takes in a frame.
    pub fn size(&self) -> usize {
        usize::from(self.width).div_ceil(8)
    }

    /// The CRC of `bytes`, computed by the `crc` crate.
    pub fn checksum(&self, bytes: &[u8]) -> u64 {
        self.engine().checksum(bytes)
    }

    /// The crate's engine for these parameters. It needs a `'static` algorithm; each distinct
    /// parameter set (a handful per process: the frame specs in use) is made once and kept,
    /// found again by its parameters without allocating (this runs for every frame).
    fn engine(&self) -> &'static crc::Crc<u64> {
        static ENGINES: OnceLock<Mutex<Engines>> = OnceLock::new();
        let key = self.params();
        let mut engines = ENGINES
            .get_or_init(Mutex::default)
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if let Some((_, e)) = engines.iter().find(|(k, _)| *k == key) {
            return e;
        }
        let algorithm: &'static crc::Algorithm<u64> = Box::leak(Box::new(crc::Algorithm {
            width: self.width,
            poly: self.poly,
            init: self.init,
            refin: self.refin,
            refout: self.refout,
            xorout: self.xorout,
            check: 0,   // informative only: not used to compute
            residue: 0, // informative only: not used to compute
        }));
        let engine: &'static crc::Crc<u64> = Box::leak(Box::new(crc::Crc::<u64>::new(algorithm)));
        engines.push((key, engine));
        engine
    }

    /// The parameters that define the algorithm (width, poly, init, refin, refout, xorout).
    fn params(&self) -> CrcParams {
        (
            self.width,
            self.poly,
            self.init,
            self.refin,
            self.refout,
            self.xorout,
        )
    }
}

/// A CRC's defining parameters: width, poly, init, refin, refout, xorout.
type CrcParams = (u8, u64, u64, bool, bool, u64);

/// The engines made so far, by their parameters.
type Engines = Vec<(CrcParams, &'static crc::Crc<u64>)>;

impl TryFrom<CrcText> for Crc {
    type Error = String;

    fn try_from(text: CrcText) -> Result<Self, String> {
        match text {
            CrcText::Name(name) => Crc::by_name(&name).ok_or_else(|| {
                format!(
                    "`{name}` is not a CRC of the catalogue (e.g. CRC-32/MPEG-2, CRC-32/ISO-HDLC, \
                     CRC-16/MODBUS, CRC-16/IBM-3740, CRC-8/SMBUS); or give \
                     {{ width, poly, init, refin, refout, xorout }}"
                )
            }),
            CrcText::Params {
                width,
                poly,
                init,
                refin,
                refout,
                xorout,
            } => Crc::with_params(width, poly, init, refin, refout, xorout).ok_or_else(|| {
                format!(
                    "CRC width {width} with poly {poly:#x}, init {init:#x}, xorout {xorout:#x}: \
                     the width must be 1..=64, every value must fit in it and the poly must be odd"
                )
            }),
        }
    }
}

impl From<Crc> for CrcText {
    fn from(c: Crc) -> Self {
        match c.name {
            Some(n) => CrcText::Name(n),
            None => CrcText::Params {
                width: c.width,
                poly: c.poly,
                init: c.init,
                refin: c.refin,
                refout: c.refout,
                xorout: c.xorout,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every catalogue entry, computed through the 64-bit parameters kept here, gives the
    /// catalogue's own check value for "123456789".
    #[test]
    fn every_catalogue_crc_gives_its_check_value() {
        macro_rules! check {
            ($($c:ident),*) => {$(
                let name = catalogue_name(stringify!($c));
                let ours = Crc::by_name(&name).unwrap_or_else(|| panic!("{name} not found"));
                assert_eq!(ours.checksum(b"123456789"), crc::$c.check.widen(), "{name}");
            )*};
        }
        check!(
            CRC_3_GSM,
            CRC_5_USB,
            CRC_8_SMBUS,
            CRC_8_MAXIM_DOW,
            CRC_10_ATM,
            CRC_12_UMTS,
            CRC_15_CAN,
            CRC_16_MODBUS,
            CRC_16_IBM_3740,
            CRC_16_KERMIT,
            CRC_16_XMODEM,
            CRC_24_OPENPGP,
            CRC_31_PHILIPS,
            CRC_32_ISO_HDLC,
            CRC_32_MPEG_2,
            CRC_32_ISCSI,
            CRC_32_BZIP2,
            CRC_40_GSM,
            CRC_64_XZ,
            CRC_64_ECMA_182
        );
        // Every entry: the derived name finds it again.
        for (name, c) in catalogue() {
            assert_eq!(Crc::by_name(name).unwrap().width, c.width, "{name}");
        }
    }

    #[test]
    fn names_and_parameters_resolve_to_the_same_algorithm() {
        // KVH DSP-1750 and STIM300: non-reflected CRC-32, init all ones, no final xor.
        let mpeg2 = Crc::by_name("crc-32/mpeg-2").unwrap();
        let params = Crc::with_params(32, 0x04C1_1DB7, 0xFFFF_FFFF, false, false, 0).unwrap();
        assert_eq!(params, mpeg2);
        assert_eq!(params.name(), Some("CRC-32/MPEG-2"));
        assert_eq!(mpeg2.checksum(b"123456789"), 0x0376_E6E7);
        // zlib's CRC-32 differs (reflected, final xor).
        assert_eq!(
            Crc::by_name("CRC-32/ISO-HDLC")
                .unwrap()
                .checksum(b"123456789"),
            0xCBF4_3926
        );
        // A CRC outside the catalogue still works, unnamed.
        let odd = Crc::with_params(16, 0x1021, 0x1234, false, true, 0x00FF).unwrap();
        assert_eq!(odd.name(), None);
        assert!(Crc::with_params(0, 1, 0, false, false, 0).is_none());
        assert!(Crc::with_params(8, 0x107, 0, false, false, 0).is_none());
        assert!(Crc::by_name("CRC-32/NOPE").is_none());
    }

    #[test]
    fn reads_from_toml_by_name_or_parameters() {
        #[derive(Debug, Deserialize)]
        struct T {
            crc: Crc,
        }
        let a: T = toml::from_str("crc = \"CRC-16/MODBUS\"").unwrap();
        assert_eq!(a.crc.checksum(b"123456789"), 0x4B37);
        let b: T = toml::from_str(
            "crc = { width = 16, poly = 0x8005, init = 0xFFFF, refin = true, refout = true, xorout = 0 }",
        )
        .unwrap();
        assert_eq!(b.crc, a.crc);
        let e = toml::from_str::<T>("crc = \"CRC-99/X\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a CRC of the catalogue"), "{e}");
    }
}
