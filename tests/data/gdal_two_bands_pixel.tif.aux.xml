<PAMDataset>
  <PAMRasterBand band="1">
    <Metadata>
      <MDI key="STATISTICS_MAXIMUM">956</MDI>
      <MDI key="STATISTICS_MEAN">705.98760107817</MDI>
      <MDI key="STATISTICS_MINIMUM">397</MDI>
      <MDI key="STATISTICS_STDDEV">133.9204428811</MDI>
      <MDI key="STATISTICS_VALID_PERCENT">100</MDI>
    </Metadata>
  </PAMRasterBand>
  <PAMRasterBand band="2">
    <Metadata>
      <MDI key="STATISTICS_MAXIMUM">255</MDI>
      <MDI key="STATISTICS_MEAN">255</MDI>
      <MDI key="STATISTICS_MINIMUM">255</MDI>
      <MDI key="STATISTICS_STDDEV">0</MDI>
      <MDI key="STATISTICS_VALID_PERCENT">100</MDI>
    </Metadata>
  </PAMRasterBand>
</PAMDataset>
