<PAMDataset>
  <PAMRasterBand band="1">
    <Metadata>
      <MDI key="STATISTICS_MAXIMUM">956000</MDI>
      <MDI key="STATISTICS_MEAN">705987.60107817</MDI>
      <MDI key="STATISTICS_MINIMUM">397000</MDI>
      <MDI key="STATISTICS_STDDEV">133920.4428811</MDI>
      <MDI key="STATISTICS_VALID_PERCENT">100</MDI>
    </Metadata>
  </PAMRasterBand>
</PAMDataset>
